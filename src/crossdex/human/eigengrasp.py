"""Eigengrasps: a linear, standardized PCA basis of the 45-d MANO finger pose.

``theta = (clip(w, min, max) @ E) * std + mean`` and ``w = ((theta - mean) / std) @ E.T``.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from crossdex.errors import AssetError, ConfigError
from crossdex.human.skeleton import PoseShapeError, check_last_dim
from crossdex.paths import reference_root

GRAB_KS = (1, 3, 9, 18, 36, 45)
_FIELDS = ("eigen_vectors", "min_values", "max_values", "mean", "std")
_NPZ_KEYS = ("eigen_vectors", "min_values", "max_values", "D_mean", "D_std")  # same order as _FIELDS


def _check_k(k: int) -> int:
    if isinstance(k, bool) or not isinstance(k, (int, np.integer)) or not 1 <= int(k) <= 45:
        raise ConfigError(f"eigengrasp k={k!r} out of range; valid: integers 1..45")
    return int(k)


@dataclass(frozen=True, eq=False)
class Eigengrasp:
    """A k-component eigengrasp basis (tensors on one device/dtype).

    ``eigen_vectors`` (k, 45) orthonormal rows in the standardized pose space; ``min_values`` /
    ``max_values`` (k,) coordinate bounds; ``mean`` / ``std`` (45,) pose standardization.
    """

    eigen_vectors: torch.Tensor
    min_values: torch.Tensor
    max_values: torch.Tensor
    mean: torch.Tensor
    std: torch.Tensor

    def __post_init__(self) -> None:
        e = torch.as_tensor(self.eigen_vectors)
        dtype = e.dtype if e.is_floating_point() else torch.float32
        fields = {}
        for name in _FIELDS:
            fields[name] = torch.as_tensor(getattr(self, name), dtype=dtype, device=e.device)
            object.__setattr__(self, name, fields[name])
        k = fields["eigen_vectors"].shape[0] if fields["eigen_vectors"].ndim == 2 else -1
        shapes = {n: tuple(v.shape) for n, v in fields.items()}
        want = {"eigen_vectors": (k, 45), "min_values": (k,), "max_values": (k,), "mean": (45,), "std": (45,)}
        if shapes != want or not 1 <= k <= 45:
            raise PoseShapeError(f"eigengrasp arrays must have shapes {want} with k in 1..45; got {shapes}")

    @property
    def k(self) -> int:
        """Number of components."""
        return self.eigen_vectors.shape[0]

    def to(self, device: torch.device | str | None = None, dtype: torch.dtype | None = None) -> Eigengrasp:
        """A copy on ``device`` with ``dtype``."""
        return Eigengrasp(*(getattr(self, n).to(device=device, dtype=dtype) for n in _FIELDS))

    def _coords(self, w: torch.Tensor | np.ndarray) -> torch.Tensor:
        w = torch.as_tensor(w, dtype=self.mean.dtype, device=self.mean.device)
        check_last_dim(w, self.k, f"eigengrasp coordinates (k={self.k})")
        return w

    def reconstruct(self, w: torch.Tensor | np.ndarray) -> torch.Tensor:
        """Finger pose ``(..., 45)`` from coordinates ``(..., k)`` (clipped to the bounds)."""
        w = self._coords(w)
        w = torch.minimum(torch.maximum(w, self.min_values), self.max_values)
        return (w @ self.eigen_vectors) * self.std + self.mean

    def project(self, theta: torch.Tensor | np.ndarray) -> torch.Tensor:
        """Coordinates ``(..., k)`` of finger poses ``(..., 45)`` (least squares, not clipped)."""
        theta = torch.as_tensor(theta, dtype=self.mean.dtype, device=self.mean.device)
        check_last_dim(theta, 45, "pose45 (15 joints x axis-angle)")
        return ((theta - self.mean) / self.std) @ self.eigen_vectors.T

    def scale_action(self, a: torch.Tensor | np.ndarray) -> torch.Tensor:
        """Map actions in [-1, 1] to coordinates: ``w = min + (a + 1) / 2 * (max - min)`` (not clamped)."""
        a = self._coords(a)
        return self.min_values + (a + 1.0) * 0.5 * (self.max_values - self.min_values)

    def sample_uniform(self, n: int, generator: torch.Generator | None = None) -> torch.Tensor:
        """``(n, k)`` coordinates drawn uniformly between the bounds (CrossDex's retargeting data)."""
        u = torch.rand(n, self.k, generator=generator, dtype=self.mean.dtype, device=self.mean.device)
        return self.min_values + u * (self.max_values - self.min_values)

    def save(self, path: str | Path) -> None:
        """Write an ``.npz`` with the GRAB file keys (``mean``/``std`` as ``D_mean``/``D_std``)."""
        np.savez(path, **{k: getattr(self, n).detach().cpu().numpy() for k, n in zip(_NPZ_KEYS, _FIELDS)})

    @classmethod
    def load(cls, path: str | Path) -> Eigengrasp:
        """Read an ``.npz`` written by :meth:`save` or a GRAB reference file (no pickle)."""
        path = Path(path)
        if not path.is_file():
            raise AssetError(f"eigengrasp file {path} not found")
        with np.load(path, allow_pickle=False) as d:
            missing = [k for k in _NPZ_KEYS if k not in d.files]
            if missing:
                raise AssetError(f"eigengrasp file {path} lacks keys {missing}; has {sorted(d.files)}")
            e, lo, hi, mean, std = (torch.from_numpy(np.asarray(d[k], dtype=np.float32)) for k in _NPZ_KEYS)
        return cls(e, lo, hi, mean, std)


def grab_eigengrasp_file(k: int = 9) -> Path:
    """``reference_root()/eigengrasps/grab_pca_<k>.npz``, the GRAB eigengrasps with ``k`` components."""
    if k not in GRAB_KS or isinstance(k, bool):
        raise ConfigError(f"GRAB eigengrasp k={k!r} not available; valid: {', '.join(map(str, GRAB_KS))}")
    return reference_root() / "eigengrasps" / f"grab_pca_{k}.npz"


def load_grab_eigengrasp(k: int = 9) -> Eigengrasp:
    """The CrossDex GRAB eigengrasps with ``k`` components (valid: 1, 3, 9, 18, 36, 45)."""
    return Eigengrasp.load(grab_eigengrasp_file(k))


def fit_pca(poses: torch.Tensor | np.ndarray, k: int) -> Eigengrasp:
    """Standardized PCA of ``(N, 45)`` poses with ``k`` components (1..45); bounds from the data."""
    k = _check_k(k)
    x = torch.as_tensor(poses)
    check_last_dim(x, 45, "poses")
    if x.ndim != 2 or x.shape[0] < 2:
        raise PoseShapeError(f"poses must have shape (N, 45) with N >= 2; got {tuple(x.shape)}")
    out_dtype = x.dtype if x.is_floating_point() else torch.float32
    x64 = x.to(torch.float64)
    mean, std = x64.mean(0), x64.std(0, unbiased=False)
    std = torch.where(std > 1e-8, std, torch.ones_like(std))
    z = (x64 - mean) / std
    evals, evecs = torch.linalg.eigh(z.T @ z / z.shape[0])
    e = evecs.flip(-1).T[:k]  # descending variance
    sign = torch.sign(e.gather(1, e.abs().argmax(1, keepdim=True)))
    e = e * sign  # deterministic: largest entry of each row positive
    w = z @ e.T
    f = [t.to(out_dtype) for t in (e, w.min(0).values, w.max(0).values, mean, std)]
    return Eigengrasp(*f)
