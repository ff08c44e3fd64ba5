"""Build what an object needs before it is simulated: its convex pieces and its surface point cloud."""

from __future__ import annotations

from crossdex.objects.catalog import DecomposeCfg, PointsCfg
from crossdex.objects.decompose import decompose
from crossdex.objects.pointcloud import surface_point_cloud


def build_object(name: str, decompose_cfg: DecomposeCfg, points: PointsCfg,
                 force: bool = False) -> tuple[str, int, float, bool]:
    """Decompose ``name`` and sample its point cloud into the build cache (both reused while their inputs match);
    returns (name, pieces, seconds of the decomposition, whether it was cached)."""
    d = decompose(name, decompose_cfg, force=force)
    surface_point_cloud(name, points.n, points.seed)
    return name, len(d.paths), d.seconds, d.cached
