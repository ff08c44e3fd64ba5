"""The observation groups and their layout.

``policy`` (teacher) = arm joints scaled to [-1, 1] (6) + palm and thumb/index/middle/ring tips in the arm base
frame (15; a hand without some of these fingers repeats its nearest finger there,
:func:`crossdex.hands.slots.obs_tip_indices`) + object position and quaternion in the arm base frame (7) + last action; ``student`` = the same with the object pose
replaced by the object point cloud (flattened ``num_points x 3``, redrawn every ``resample_points_every`` steps).
Optional terms (``obs_hand_dof``: the hand's joints padded to 22, ``obs_embodiment_label``: a one-hot of 16 slots,
``obs_mount_offset``) are appended to both; their widths are fixed (:mod:`crossdex.hands.slots`), so one policy's
input has the same width for every hand and every registry. Every group is clipped to ``obs_clip``, NaNs zeroed.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import torch
from tensordict import TensorDict

from crossdex.envs.actions import unscale_from_limits
from crossdex.envs.config import GraspEnvCfg
from crossdex.envs.hand_group import NUM_ARM, NUM_OBS_TIPS, HandGroup
from crossdex.envs.pointcloud import object_point_cloud
from crossdex.envs.world_state import BaseFrame
from crossdex.hands.slots import LABEL_WIDTH, MAX_HAND_DOF
from crossdex.utils.math import quat_apply


@dataclass(frozen=True)
class ObservationLayout:
    """The terms of each observation group, in order, with their widths."""

    num_actions: int
    num_points: int
    hand_dof: bool = False
    embodiment_label: bool = False
    mount_offset: bool = False

    @classmethod
    def of(cls, cfg: GraspEnvCfg, num_actions: int) -> "ObservationLayout":
        return cls(num_actions, cfg.num_points, cfg.obs_hand_dof, cfg.obs_embodiment_label, cfg.obs_mount_offset)

    def terms(self, group: str) -> list[tuple[str, int]]:
        """``(name, width)`` of every term of ``group`` (``policy`` or ``student``), in order."""
        if group not in ("policy", "student"):
            raise KeyError(f"observation group {group!r}; valid: policy, student")
        scene = [("object_pose", 7)] if group == "policy" else [("cloud", 3 * self.num_points)]
        extra = ([("hand_dof", MAX_HAND_DOF)] * self.hand_dof
                 + [("embodiment_label", LABEL_WIDTH)] * self.embodiment_label
                 + [("mount_offset", 3)] * self.mount_offset)
        return [("arm", NUM_ARM), ("keypoints", 3 * (1 + NUM_OBS_TIPS)), *scene, ("actions", self.num_actions), *extra]

    def width(self, group: str) -> int:
        return sum(w for _, w in self.terms(group))

    def slice(self, group: str, term: str) -> slice:
        """Where ``term`` sits in ``group``."""
        start = 0
        for name, w in self.terms(group):
            if name == term:
                return slice(start, start + w)
            start += w
        raise KeyError(f"observation group {group!r} has no term {term!r}; it has "
                       f"{', '.join(n for n, _ in self.terms(group))}")


class Observations:
    """Builds the observation groups of every env from its world state; holds the student's point-cloud draw."""

    def __init__(self, cfg: GraspEnvCfg, groups: Sequence[HandGroup], slices: Sequence[slice], frame: BaseFrame,
                 layout: ObservationLayout, object_index: torch.Tensor, object_scale: torch.Tensor,
                 embodiment_label: torch.Tensor, mount_offset: torch.Tensor, device: torch.device):
        self.cfg, self.groups, self.slices, self.frame, self.layout = cfg, list(groups), list(slices), frame, layout
        self.object_index, self.object_scale = object_index, object_scale
        self.embodiment_label, self.mount_offset = embodiment_label, mount_offset  # read at every build
        self.points = None  # (num_objects, 4096, 3) object-frame surface points
        if cfg.student_obs:
            self.points = torch.stack([object_point_cloud(o) for o in cfg.objects]).to(device)
        self.point_ids = torch.zeros(object_index.shape[0], cfg.num_points, dtype=torch.long, device=device)

    def resample_due(self, step: int) -> bool:
        """Whether the student's point cloud is drawn anew at common step ``step``."""
        return self.points is not None and step % self.cfg.resample_points_every == 0

    def build(self, s: dict[str, torch.Tensor], actions: torch.Tensor, resample: bool,
              gen: torch.Generator) -> TensorDict:
        """The groups from world state ``s`` (:func:`crossdex.envs.world_state.world_state`) and the last
        ``actions``; ``resample``: draw the point cloud's points anew from ``gen`` first."""
        arm = torch.cat([unscale_from_limits(s["arm_q"][sl], g.arm_lo, g.arm_hi)
                         for sl, g in zip(self.slices, self.groups)])
        keypoints = self.frame.point(torch.cat([s["palm"][:, None], s["tips"]], dim=1)).flatten(1)
        obj_pos = self.frame.point(s["object_pos"])
        obj_quat = self.frame.orientation(s["object_quat"])
        extra = ([s["hand_q"]] * self.layout.hand_dof + [self.embodiment_label] * self.layout.embodiment_label
                 + [self.mount_offset] * self.layout.mount_offset)
        groups = {"policy": torch.cat([arm, keypoints, obj_pos, obj_quat, actions, *extra], dim=-1)}
        if self.points is not None:
            groups["student"] = torch.cat([arm, keypoints, self.cloud(s, resample, gen), actions, *extra], dim=-1)
        clip = self.cfg.obs_clip
        return TensorDict({k: torch.nan_to_num(v).clamp(-clip, clip) for k, v in groups.items()},
                          batch_size=[actions.shape[0]], device=actions.device)

    def cloud(self, s: dict[str, torch.Tensor], resample: bool, gen: torch.Generator) -> torch.Tensor:
        """(num_envs, 3 num_points) the object's sampled surface points in the arm base frame."""
        if resample:
            self.point_ids.copy_(torch.randint(0, self.points.shape[1], self.point_ids.shape,
                                               device=self.point_ids.device, generator=gen))
        local = self.points[self.object_index[:, None], self.point_ids]  # (N, P, 3) object frame, scale 1
        if self.cfg.object_scales is not None:
            local = local * self.object_scale[:, None, None]
        quat = s["object_quat"][:, None].expand(-1, local.shape[1], 4)
        return self.frame.point(quat_apply(quat, local) + s["object_pos"][:, None]).flatten(1)
