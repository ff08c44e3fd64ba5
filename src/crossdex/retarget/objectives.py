"""Retargeting objectives on fingertip targets in the robot palm frame (relative to the palm centre).

Every objective is a set of V *vectors* between keypoints, ``v = p[task] - p[origin]`` where
``p`` are the fingertips and index ``-1`` is the palm centre (the origin of the frame), a
reference vector per target and a per-vector weight. The cost of a configuration ``q`` is

    cost(q) = sum_v  c_v * rho(|| v(q) - ref_v ||)

with ``rho`` either the Huber / smooth-L1 function of width ``delta``
(``rho(d) = d^2 / (2 delta)`` for ``d < delta``, ``d - delta / 2`` beyond, as torch's
``SmoothL1Loss(beta=delta)``) or the squared loss ``rho(d) = d^2 / 2``. The optimizer adds the
joint-space term (see :mod:`crossdex.retarget.optimizer`).

* ``position``: the F fingertips themselves (task = tip, origin = palm centre), ``c = 1 / F``,
  squared loss. (The palm centre is the frame origin, so its own position term is constant and
  left out.) Use it to track absolute keypoints, e.g. the robot's own tips.
* ``vector``: the F palm-centre -> fingertip vectors, ``c = 1 / F``, Huber with ``delta = 0.02``
  (dex-retargeting's ``VectorOptimizer``). In this palm-fixed frame it differs from ``position``
  only by the robust loss.
* ``dexpilot``: DexPilot (Handa et al. 2020) as generalised by dex-retargeting's
  ``DexPilotOptimizer``: all fingertip-pair vectors ``tip_i - tip_j`` (i < j, thumb = 0;
  the F-1 thumb pairs form S1, the other pairs S2) and the F palm-centre -> tip vectors.
  Constants (dex-retargeting): Huber ``delta = 0.03``; a thumb pair is *projected* when the
  human (unscaled) distance is below ``project_dist = 0.03`` m (with a sequence, it stays
  projected until it exceeds ``escape_dist = 0.05`` m); a finger pair (S2) is projected when both
  its fingers are projected with the thumb and its human distance is at most 0.03 m. Projected
  references keep the human direction with a fixed length, ``eta1 = 1e-4`` m (S1: tips
  touching) and ``eta2 = 0.03`` m (S2: fingers side by side); others are the scaled human vector.
  Weights: 1 for unprojected pairs, 200 for projected S1, 400 for projected S2, and
  ``n_pairs + F`` for each palm vector (6 for three fingers, 10 for four, 15 for five); all divided by V.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

from crossdex.errors import UnknownNameError
from crossdex.human.skeleton import PoseShapeError

OBJECTIVES = ("dexpilot", "vector", "position")


@dataclass
class ObjectiveTerms:
    """What the optimizer needs for one batch: references (B, V, 3) and weights (B, V)."""

    reference: torch.Tensor
    weight: torch.Tensor
    projected: torch.Tensor | None = None  # (B, n_pairs) bool, dexpilot only


class Objective:
    """Base class: vector index pairs, robust loss, references from the targets."""

    name = "base"

    def __init__(self, num_fingers: int, loss: str, delta: float = 0.02):
        if not 3 <= num_fingers <= 5:
            raise PoseShapeError(f"objectives need 3 to 5 fingertips (thumb first), got {num_fingers}")
        self.num_fingers = num_fingers
        self.loss, self.delta = loss, float(delta)
        self.task, self.origin = self._pairs()

    def _pairs(self) -> tuple[list[int], list[int]]:
        f = self.num_fingers
        return list(range(f)), [-1] * f

    @property
    def num_vectors(self) -> int:
        return len(self.task)

    def terms(self, targets: torch.Tensor, scale: float = 1.0, state: torch.Tensor | None = None) -> ObjectiveTerms:
        """References and weights for fingertip ``targets`` (B, F, 3) (already scaled by ``scale``)."""
        ref = self.vectors(targets)
        w = torch.full(ref.shape[:2], 1.0 / self.num_vectors, dtype=ref.dtype, device=ref.device)
        return ObjectiveTerms(ref, w)

    def check_targets(self, targets: torch.Tensor) -> None:
        if targets.ndim != 3 or tuple(targets.shape[1:]) != (self.num_fingers, 3):
            raise PoseShapeError(
                f"{self.name} targets must have shape (B, {self.num_fingers}, 3); got {tuple(targets.shape)}"
            )

    def vectors(self, points: torch.Tensor) -> torch.Tensor:
        """``points[task] - points[origin]`` (B, V, 3); origin -1 is the palm centre (zero)."""
        b = points.shape[0]
        padded = torch.cat([points, torch.zeros(b, 1, 3, dtype=points.dtype, device=points.device)], dim=1)
        task = torch.tensor(self.task, device=points.device)
        origin = torch.tensor([o if o >= 0 else self.num_fingers for o in self.origin], device=points.device)
        return padded[:, task] - padded[:, origin]

    def vector_jacobians(self, jac: torch.Tensor) -> torch.Tensor:
        """Fingertip Jacobians (B, F, 3, n) -> vector Jacobians (B, V, 3, n)."""
        b, _, _, n = jac.shape
        padded = torch.cat([jac, torch.zeros(b, 1, 3, n, dtype=jac.dtype, device=jac.device)], dim=1)
        task = torch.tensor(self.task, device=jac.device)
        origin = torch.tensor([o if o >= 0 else self.num_fingers for o in self.origin], device=jac.device)
        return padded[:, task] - padded[:, origin]

    def rho(self, dist: torch.Tensor) -> torch.Tensor:
        """Per-vector loss of the residual norms ``dist`` (B, V)."""
        if self.loss == "squared":
            return 0.5 * dist**2
        d = self.delta
        return torch.where(dist < d, 0.5 * dist**2 / d, dist - 0.5 * d)

    def irls(self, dist: torch.Tensor) -> torch.Tensor:
        """Gauss-Newton (IRLS) weight ``rho'(d) / d``: the quadratic ``w d^2 / 2`` touching ``rho`` at d."""
        if self.loss == "squared":
            return torch.ones_like(dist)
        d = self.delta
        return torch.where(dist < d, torch.full_like(dist, 1.0 / d), 1.0 / dist.clamp_min(d))

    def cost(self, vectors: torch.Tensor, terms: ObjectiveTerms) -> torch.Tensor:
        """Task cost (B,) of robot vectors (B, V, 3)."""
        dist = torch.linalg.norm(vectors - terms.reference, dim=-1)
        return (terms.weight * self.rho(dist)).sum(-1)


class PositionObjective(Objective):
    name = "position"

    def __init__(self, num_fingers: int):
        super().__init__(num_fingers, loss="squared")


class VectorObjective(Objective):
    name = "vector"

    def __init__(self, num_fingers: int, delta: float = 0.02):
        super().__init__(num_fingers, loss="huber", delta=delta)


class DexPilotObjective(Objective):
    name = "dexpilot"

    def __init__(
        self,
        num_fingers: int,
        delta: float = 0.03,
        project_dist: float = 0.03,
        escape_dist: float = 0.05,
        eta1: float = 1e-4,
        eta2: float = 3e-2,
        s2_dist: float = 0.03,
        weight_s1: float = 200.0,
        weight_s2: float = 400.0,
    ):
        self.project_dist, self.escape_dist = project_dist, escape_dist
        self.eta1, self.eta2, self.s2_dist = eta1, eta2, s2_dist
        self.weight_s1, self.weight_s2 = weight_s1, weight_s2
        super().__init__(num_fingers, loss="huber", delta=delta)
        f = num_fingers
        self.n_s1 = f - 1
        self.n_pairs = f * (f - 1) // 2
        # For each S2 pair (i, j) (i, j >= 1) the S1 pairs (0, i) and (0, j) are S1 entries i-1, j-1.
        s2 = [(i, j) for i in range(1, f) for j in range(i + 1, f)]
        self._s2_a = [i - 1 for i, _ in s2]
        self._s2_b = [j - 1 for _, j in s2]

    def _pairs(self) -> tuple[list[int], list[int]]:
        f = self.num_fingers
        task, origin = [], []
        for i in range(f - 1):  # thumb pairs first (S1), then the other finger pairs (S2)
            for j in range(i + 1, f):
                task.append(i)
                origin.append(j)
        task += list(range(f))
        origin += [-1] * f
        return task, origin

    def terms(self, targets: torch.Tensor, scale: float = 1.0, state: torch.Tensor | None = None) -> ObjectiveTerms:
        """DexPilot references and weights; ``state`` (B, n_pairs) bool: last frame's projection (hysteresis)."""
        vec = self.vectors(targets)  # scaled target vectors (B, V, 3)
        pair = vec[:, : self.n_pairs]
        dist = torch.linalg.norm(pair, dim=-1)
        human = dist / float(scale)  # thresholds apply to the unscaled human distances (dex-retargeting)
        s1 = human[:, : self.n_s1]
        proj_s1 = s1 < self.project_dist
        if state is not None:
            keep = state[:, : self.n_s1] & (s1 <= self.escape_dist)
            proj_s1 = proj_s1 | keep
        proj_s2 = proj_s1[:, self._s2_a] & proj_s1[:, self._s2_b] & (human[:, self.n_s1 :] <= self.s2_dist)
        projected = torch.cat([proj_s1, proj_s2], dim=1)
        length = torch.tensor([self.eta1] * self.n_s1 + [self.eta2] * (self.n_pairs - self.n_s1),
                              dtype=vec.dtype, device=vec.device)
        direction = pair / (dist[..., None] + 1e-6)
        ref_pairs = torch.where(projected[..., None], direction * length[:, None], pair)
        ref = torch.cat([ref_pairs, vec[:, self.n_pairs :]], dim=1)
        high = torch.tensor([self.weight_s1] * self.n_s1 + [self.weight_s2] * (self.n_pairs - self.n_s1),
                            dtype=vec.dtype, device=vec.device)
        w_pairs = torch.where(projected, high, torch.ones_like(high))
        w_palm = torch.full((vec.shape[0], self.num_fingers), float(self.n_pairs + self.num_fingers),
                            dtype=vec.dtype, device=vec.device)
        weight = torch.cat([w_pairs, w_palm], dim=1) / self.num_vectors
        return ObjectiveTerms(ref, weight, projected)


def make_objective(name: str, num_fingers: int) -> Objective:
    """``"dexpilot"``, ``"vector"`` or ``"position"``; other names raise :class:`UnknownNameError`."""
    classes = {"dexpilot": DexPilotObjective, "vector": VectorObjective, "position": PositionObjective}
    if name not in classes:
        raise UnknownNameError("retargeting objective", name, OBJECTIVES)
    return classes[name](num_fingers)
