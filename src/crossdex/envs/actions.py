"""Policy actions -> joint targets: arm joints scaled to their limits, hand through eigengrasps + retargeting.

Eigengrasp mode (CrossDex): ``a = [a_arm (6), a_hand (k)]`` in [-1, 1];
``w = min + (a_hand + 1) / 2 * (max - min)``, ``pose = (w @ E) * std + mean`` (45-d human finger pose),
``q_hand = retarget_net(pose)``, clamped to the joint limits. Raw mode (baselines): ``a_hand`` holds the hand
joint targets directly, padded to 22 (``crossdex.hands.slots.MAX_HAND_DOF``); each hand reads its first ``num_dof``
entries.
"""

from __future__ import annotations

import logging
from collections.abc import Iterable
from typing import Callable

import torch

from crossdex.errors import CrossDexError
from crossdex.hands import HandCfg, load_hand
from crossdex.human import Eigengrasp, load_grab_eigengrasp
from crossdex.scene.urdf import mesh_files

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
