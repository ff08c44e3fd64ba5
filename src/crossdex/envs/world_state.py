"""What the worlds hold: every hand group's poses and distances in the world frame (reward, success, resets), and
the arm base frame the observations and the cartesian arm actions are expressed in."""

from __future__ import annotations

from collections.abc import Sequence

import torch

from crossdex.envs.hand_group import HandGroup
from crossdex.utils.math import quat_apply, quat_conj, quat_mul


class BaseFrame:
    """The arm base's pose in the world; maps world points and orientations into the base frame."""

    def __init__(self, pos: Sequence[float], quat: Sequence[float], device: torch.device):
        self.pos = torch.tensor(pos, device=device, dtype=torch.float32)
        self.quat_inv = quat_conj(torch.tensor(quat, device=device, dtype=torch.float32))

    def point(self, p: torch.Tensor) -> torch.Tensor:
        """World points (..., 3) in the base frame."""
        return quat_apply(self.quat_inv.expand(*p.shape[:-1], 4), p - self.pos)

    def orientation(self, q: torch.Tensor) -> torch.Tensor:
        """World orientations (..., 4, wxyz) in the base frame."""
        return quat_mul(self.quat_inv.expand(*q.shape[:-1], 4), q)


def world_state(groups: Sequence[HandGroup], object_point: str, max_hand_dof: int) -> dict[str, torch.Tensor]:
    """World-frame quantities of every env, concatenated over ``groups`` (views are copied).

    ``object_point``: ``com`` measures the reward's distances and the height from the object's centre of mass
    (the height as the nominal origin's, i.e. the COM's height minus its offset in the body), else from the body
    origin. ``hand_q`` is padded with zeros to ``max_hand_dof``.
    """
    palm, tips, tip_mean, obj_pos, obj_quat, arm_q, hand_q = [], [], [], [], [], [], []
    obj_point, height = [], []
    use_com = object_point == "com"
    for g in groups:
        palm.append(g.site_xpos[:, g.palm_site])
        tip_mean.append(g.site_xpos[:, g.all_tip_sites])  # all fingertips of the hand, for the reward
        tips.append(g.site_xpos[:, g.tip_sites])
        obj_pos.append(g.xpos[:, g.obj_body])
        obj_quat.append(g.xquat[:, g.obj_body])
        if use_com:
            obj_point.append(g.xipos[:, g.obj_body])
            height.append(g.xipos[:, g.obj_body, 2] - g.obj_com_local[:, 2])
        else:
            obj_point.append(g.xpos[:, g.obj_body])
            height.append(g.xpos[:, g.obj_body, 2])
        arm_q.append(g.qpos[:, g.arm_qadr])
        pad = torch.zeros(g.num_envs, max_hand_dof, device=g.qpos.device)
        pad[:, : g.num_dof] = g.qpos[:, g.hand_qadr]
        hand_q.append(pad)
    point = torch.cat(obj_point)
    tip_dist = torch.cat([(t - o[:, None]).norm(dim=-1).mean(-1) for t, o in zip(tip_mean, obj_point)])
    return {"palm": torch.cat(palm), "tips": torch.cat(tips), "object_pos": torch.cat(obj_pos),
            "object_quat": torch.cat(obj_quat), "object_point": point, "height": torch.cat(height),
            "arm_q": torch.cat(arm_q), "hand_q": torch.cat(hand_q), "tip_dist": tip_dist,
            "palm_dist": (torch.cat(palm) - point).norm(dim=-1)}
