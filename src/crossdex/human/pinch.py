"""A pinch in eigengrasp space: the coordinates whose human hand brings two fingertips together.

GRAB's first eigengrasp closes the hand into a power grasp, which passes over a thin object lying on the table (a
spoon) without touching it; a precision grasp needs the thumb's and the index finger's tips to meet. This finds
such coordinates inside the basis's bounds by gradient descent on the human hand's keypoints (many starts, the
best kept), so a robot hand gets its pinch through its own retarget network, as a policy's action would.
"""

from __future__ import annotations

import torch

from crossdex.errors import ConfigError, UnknownNameError
from crossdex.human.eigengrasp import Eigengrasp
from crossdex.human.kinematics import HumanHand
from crossdex.human.skeleton import FINGERS

TIP_OFFSET = 16  # MANO keypoint order: 16 joints, then the tips thumb, index, middle, ring, little


def pinch_coordinates(basis: Eigengrasp, fingers: tuple[str, str] = ("thumb", "index"), starts: int = 64,
                      steps: int = 300, seed: int = 0, hand: HumanHand | None = None) -> torch.Tensor:
    """Coordinates ``(k,)`` within ``basis``'s bounds that minimise the distance between the tips of ``fingers``
    (a weak pull towards the mean pose, ``w = 0``, breaks ties), from ``starts`` uniform starts with Adam.
    Deterministic for a seed. With few components (k = 1) no pinch may exist: check :func:`tip_distance`."""
    tips = _tip_ids(fingers)
    hand = hand if hand is not None else HumanHand()
    b = basis.to("cpu", torch.float32)
    w = b.sample_uniform(starts, torch.Generator().manual_seed(seed)).requires_grad_(True)
    opt = torch.optim.Adam([w], lr=0.05)
    for _ in range(steps):
        loss = tip_distance(b, w, tips, hand).sum() + 1e-3 * (w ** 2).sum()
        opt.zero_grad()
        loss.backward()
        opt.step()
        with torch.no_grad():
            w.copy_(torch.minimum(torch.maximum(w, b.min_values), b.max_values))
    with torch.no_grad():
        best = int(tip_distance(b, w, tips, hand).argmin())
    return w[best].detach().to(basis.mean.device)


def tip_distance(basis: Eigengrasp, w: torch.Tensor, tips: tuple[int, int] = (0, 1),
                 hand: HumanHand | None = None) -> torch.Tensor:
    """Distance (m) between two human fingertips (indices into thumb, index, middle, ring, little) of the poses of
    coordinates ``w`` ``(..., k)``."""
    kp = (hand if hand is not None else HumanHand()).keypoints(basis.reconstruct(w))
    return (kp[..., TIP_OFFSET + tips[0], :] - kp[..., TIP_OFFSET + tips[1], :]).norm(dim=-1)


def _tip_ids(fingers: tuple[str, str]) -> tuple[int, int]:
    for f in fingers:
        if f not in FINGERS:
            raise UnknownNameError("finger", f, FINGERS)
    if len(fingers) != 2 or fingers[0] == fingers[1]:
        raise ConfigError(f"pinch fingers {fingers}: give two different fingers of {', '.join(FINGERS)}")
    return FINGERS.index(fingers[0]), FINGERS.index(fingers[1])
