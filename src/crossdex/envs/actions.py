"""Policy actions -> joint targets: arm joints scaled to their limits, hand through eigengrasps + retargeting.

Eigengrasp mode (CrossDex): ``a = [a_arm (6), a_hand (k)]`` in [-1, 1];
``w = min + (a_hand + 1) / 2 * (max - min)``, ``pose = (w @ E) * std + mean`` (45-d human finger pose),
``q_hand = retarget_net(pose)``, clamped to the joint limits. Raw mode (baselines): ``a_hand`` holds the hand
joint targets directly, padded to 22 (``crossdex.hands.slots.MAX_HAND_DOF``); each hand reads its first ``num_dof``
entries.
"""

from __future__ import annotations

import logging
from collections.abc import Iterable, Sequence
from typing import TYPE_CHECKING, Callable

import torch

from crossdex.envs.arm_control import joint_step, palm_jacobian, twist_scales
from crossdex.envs.hand_group import NUM_ARM
from crossdex.errors import CrossDexError
from crossdex.hands import HandCfg, load_hand
from crossdex.hands.slots import MAX_HAND_DOF
from crossdex.human import Eigengrasp, load_grab_eigengrasp
from crossdex.scene.urdf import mesh_files

if TYPE_CHECKING:
    from crossdex.envs.config import GraspEnvCfg
    from crossdex.envs.hand_group import HandGroup

log = logging.getLogger(__name__)

RetargetFn = Callable[[torch.Tensor], torch.Tensor]  # (B, 45) human pose -> (B, num_dof) hand joints


def scale_to_limits(a: torch.Tensor, lo: torch.Tensor, hi: torch.Tensor) -> torch.Tensor:
    """[-1, 1] -> [lo, hi]."""
    return lo + 0.5 * (a + 1.0) * (hi - lo)


def unscale_from_limits(q: torch.Tensor, lo: torch.Tensor, hi: torch.Tensor) -> torch.Tensor:
    """[lo, hi] -> [-1, 1]."""
    return 2.0 * (q - lo) / (hi - lo) - 1.0


class StandInRetarget(torch.nn.Module):
    """A stand-in for a missing retarget network, for tests only: every joint closes with the pose's mean flexion.

    ``q = lo + (hi - lo) * clip(mean(pose) / 0.2, 0, 1)``: the flat hand (pose 0) maps to the lower limits and
    GRAB's power grasp (mean finger angle about 0.17 rad) to nearly closed; which finger moves is ignored.
    Real runs use the trained network (``make retarget``).
    """

    def __init__(self, lo: torch.Tensor, hi: torch.Tensor):
        super().__init__()
        self.register_buffer("lo", lo.clone())
        self.register_buffer("hi", hi.clone())

    def forward(self, pose: torch.Tensor) -> torch.Tensor:
        closure = (pose.mean(dim=-1, keepdim=True) / 0.2).clamp(0.0, 1.0)
        return self.lo + (self.hi - self.lo) * closure


def require_retarget_nets(hands: Iterable[str], k: int, objective: str, allow_standin: bool = False) -> None:
    """One :class:`CrossDexError` naming every hand of ``hands`` without a usable retarget network (none built here,
    none shipped, or only ones built from other inputs; ``crossdex.retarget.network.find_retarget_net``), with the
    command that builds them all and a rough time. Nothing to check with ``allow_standin``. A hand's malformed URDF
    or missing mesh is reported as such first (the nets' fingerprint of their inputs would only call them stale)."""
    if allow_standin:
        return
    from crossdex.retarget.network import find_retarget_net, rebuild_hint

    hands = list(dict.fromkeys(hands))
    for hand in hands:
        cfg = load_hand(hand)
        for urdf in (cfg.urdf_path, cfg.hand_urdf_path):
            mesh_files(urdf)
    missing = {h: c for h in hands if (c := find_retarget_net(h, k, objective)).weights is None}
    if missing:
        names = ", ".join(missing)
        why = "; ".join(f"{h}: {c.reason}" for h, c in missing.items())
        raise CrossDexError(f"no usable retarget network (k={k}, {objective}) for {len(missing)} of {len(hands)} "
                            f"hands: {names}; {rebuild_hint(list(missing), k, objective)} "
                            f"(or set allow_standin_retarget in tests) [{why}]")


def load_retargeter(hand: HandCfg, k: int, objective: str, lo: torch.Tensor, hi: torch.Tensor,
                    device: torch.device, allow_standin: bool) -> RetargetFn:
    """The trained retarget network of ``hand`` (built here, or shipped in models/retarget), or the stand-in if
    allowed. An env of several hands calls :func:`require_retarget_nets` first, so one error names every hand."""
    try:
        from crossdex.retarget.network import load_retarget_net

        net = load_retarget_net(hand.name, k=k, objective=objective, device=device)
    except (CrossDexError, ImportError, FileNotFoundError) as exc:
        if not allow_standin:
            msg = str(exc) if isinstance(exc, CrossDexError) else f"hand {hand.name!r} (k={k}, {objective}): {exc}"
            raise CrossDexError(f"{msg} (or set allow_standin_retarget in tests)") from exc
        log.warning("hand %s: no retarget network (%s); using the linear stand-in", hand.name, exc)
        return StandInRetarget(lo, hi).to(device)
    net.eval()
    for p in net.parameters():
        p.requires_grad_(False)
    return net


class EigengraspActions:
    """Shared eigengrasp basis (k coefficients) on the env's device."""

    def __init__(self, k: int, device: torch.device):
        self.basis: Eigengrasp = load_grab_eigengrasp(k).to(device, torch.float32)
        self.k = k

    def pose(self, a_hand: torch.Tensor) -> torch.Tensor:
        """(B, k) actions in [-1, 1] -> (B, 45) human finger poses."""
        return self.basis.reconstruct(self.basis.scale_action(a_hand))


class ActionMap:
    """Normalised policy actions -> every hand group's joint targets, smoothed and written to its ``ctrl``.

    Arm: ``arm_action: absolute`` scales the 6 arm actions to the joint limits; ``delta`` moves the targets by
    ``arm_delta_scale * a``; ``cartesian`` by the joint step of a palm twist (:mod:`crossdex.envs.arm_control`);
    the last two are not smoothed. Hand: eigengrasps through the hand's retarget network, or raw joint targets.
    Targets are smoothed with the moving average ``action_moving_average`` and clamped to the joint limits.
    ``targets[i]`` (group ``i``'s ctrl order: arm, then driven hand joints) and ``frozen_targets[i]`` (those of its
    envs in a forced-lift hold) are updated in place.
    """

    def __init__(self, cfg: GraspEnvCfg, groups: Sequence[HandGroup], slices: Sequence[slice],
                 base_quat_inv: torch.Tensor, device: torch.device):
        self.cfg, self.groups, self.slices, self.base_quat_inv = cfg, list(groups), list(slices), base_quat_inv
        self.eigen: EigengraspActions | None = None
        self.retargeters: list[RetargetFn] = []
        if cfg.action_mode == "eigengrasp":
            self.eigen = EigengraspActions(cfg.num_eigengrasps, device)
            self.num_actions = NUM_ARM + cfg.num_eigengrasps
            self.retargeters = [load_retargeter(g.hand, cfg.num_eigengrasps, cfg.retarget_objective, g.hand_lo,
                                                g.hand_hi, device, cfg.allow_standin_retarget) for g in self.groups]
        else:
            self.num_actions = NUM_ARM + MAX_HAND_DOF
        self.twist_scale = twist_scales(cfg.arm_linear_scale, cfg.arm_angular_scale, device)
        self.targets = [torch.zeros(g.num_envs, g.ctrl.shape[1], device=device) for g in self.groups]
        self.frozen_targets = [torch.zeros_like(t) for t in self.targets]

    def hand_joint_targets(self, i: int, a_hand: torch.Tensor) -> torch.Tensor:
        """Every hand joint's position (``info.hand_joints`` order, coupled ones included) that group ``i``'s
        normalised hand actions ``a_hand`` ask for, within the joint limits."""
        g = self.groups[i]
        if self.eigen is not None:
            q = self.retargeters[i](self.eigen.pose(a_hand))
        else:
            q = scale_to_limits(a_hand[:, : g.num_dof], g.hand_lo, g.hand_hi)
        return torch.minimum(torch.maximum(q, g.hand_lo), g.hand_hi)

    def hand_targets(self, i: int, a_hand: torch.Tensor) -> torch.Tensor:
        """Joint targets of group ``i``'s actuated joints (``driven_idx`` order) for ``a_hand``, before smoothing."""
        return self.hand_joint_targets(i, a_hand)[:, self.groups[i].driven_idx]

    def palm_jacobian(self, g: HandGroup) -> torch.Tensor:
        """(n, 6, 6) Jacobian of the palm twist (linear; angular, arm base frame) over ``g``'s arm joints, now."""
        return palm_jacobian(g.xanchor[:, g.arm_jid], g.xaxis[:, g.arm_jid], g.site_xpos[:, g.palm_site],
                             self.base_quat_inv)

    def arm_step(self, g: HandGroup, a_arm: torch.Tensor) -> torch.Tensor:
        """The arm targets' step (rad) of ``g`` for arm actions ``a_arm`` (``delta`` or ``cartesian``)."""
        if self.cfg.arm_action == "delta":
            return self.cfg.arm_delta_scale * a_arm
        return joint_step(self.palm_jacobian(g), a_arm * self.twist_scale, self.cfg.arm_ik_damping,
                          self.cfg.arm_delta_scale)

    def apply(self, actions: torch.Tensor, holding: torch.Tensor | None) -> None:
        """Move every group's targets for ``actions`` (num_envs, num_actions) and write them to ``ctrl``; envs where
        ``holding`` (a forced-lift hold; None: no hold rule) keep their frozen targets."""
        alpha = self.cfg.action_moving_average
        for i, (g, sl) in enumerate(zip(self.groups, self.slices)):
            a, prev = actions[sl], self.targets[i]
            if self.cfg.arm_action != "absolute":  # unsmoothed: the step is the action
                arm = prev[:, :NUM_ARM] + self.arm_step(g, a[:, :NUM_ARM])
                arm = torch.minimum(torch.maximum(arm, g.arm_lo), g.arm_hi)
            else:
                arm = alpha * scale_to_limits(a[:, :NUM_ARM], g.arm_lo, g.arm_hi) + (1.0 - alpha) * prev[:, :NUM_ARM]
            hand = alpha * self.hand_targets(i, a[:, NUM_ARM:]) + (1.0 - alpha) * prev[:, NUM_ARM:]
            targets = torch.cat([arm, hand], dim=-1)
            if holding is not None:
                targets = torch.where(holding[sl, None], self.frozen_targets[i], targets)
            prev.copy_(targets)
            g.ctrl.copy_(prev)

    def freeze_where(self, start: torch.Tensor) -> None:
        """Where ``start`` (a forced-lift hold begins): freeze the arm where it is and the hand where it is driven
        (the official test)."""
        for i, (g, sl) in enumerate(zip(self.groups, self.slices)):
            frozen = torch.cat([g.qpos[:, g.arm_qadr], self.targets[i][:, NUM_ARM:]], dim=-1)
            self.frozen_targets[i].copy_(torch.where(start[sl, None], frozen, self.frozen_targets[i]))

    def arm_actions_for(self, arm_targets: torch.Tensor) -> torch.Tensor:
        """The normalised arm actions (num_envs, 6) that drive every env's arm targets towards ``arm_targets``
        (normalised to the joint limits, as absolute arm actions are): those targets themselves with
        ``arm_action: absolute``; with ``delta`` the joint step towards them and with ``cartesian`` the palm twist
        of that step (to first order), clipped to [-1, 1] (scripted controllers)."""
        if self.cfg.arm_action == "absolute":
            return arm_targets
        steps = []
        for i, (g, sl) in enumerate(zip(self.groups, self.slices)):
            dq = scale_to_limits(arm_targets[sl], g.arm_lo, g.arm_hi) - self.targets[i][:, :NUM_ARM]
            if self.cfg.arm_action == "delta":
                steps.append(dq / self.cfg.arm_delta_scale)
            else:
                steps.append((self.palm_jacobian(g) @ dq[..., None]).squeeze(-1) / self.twist_scale)
        return torch.cat(steps).clamp(-1.0, 1.0)
