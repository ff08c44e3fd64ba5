"""Convex decomposition (CoACD) with a per-object cache, and mass / inertia of the objects.

Cache layout (``cache_dir("objects", name, method)``): ``piece_00.obj`` ... and ``meta.json`` (written last,
so a folder without it is an interrupted run). A cached result is reused while ``meta.json``'s ``params_hash``
(parameters + mesh file hash + :data:`PIPELINE_VERSION`) matches.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import trimesh
from scipy.spatial import ConvexHull, QhullError

from crossdex.errors import AssetError
from crossdex.objects.catalog import DecomposeCfg, MassCfg, default_cfg, load_mesh, mesh_sha256, object_info
from crossdex.paths import cache_dir

PIPELINE_VERSION = 2  # bump when the code changes its output for the same parameters


# -------------------------------------------------------------------------------------------- helpers


def params_hash(name: str, cfg: DecomposeCfg) -> str:
    """Cache key of one object's decomposition."""
    payload = {"version": PIPELINE_VERSION, "mesh_sha256": mesh_sha256(name), "params": dataclasses.asdict(cfg)}
    return hashlib.sha256(json.dumps(payload, sort_keys=True).encode()).hexdigest()[:16]


def _cap_vertices(points: np.ndarray, k: int) -> np.ndarray:
    """At most ``k`` of ``points`` (hull vertices), chosen in quickhull order: start from the 6 axis extremes
    (so the bbox is kept), then repeatedly add the point farthest outside the current hull."""
    points = np.asarray(points, dtype=np.float64)
    if len(points) <= k:
        return points
    chosen = list(dict.fromkeys([int(i) for i in (*points.argmin(0), *points.argmax(0))]))[:k]
    while len(chosen) < k:
        try:
            planes = ConvexHull(points[chosen]).equations  # rows (n, d): n.x + d <= 0 inside
        except QhullError:  # fewer than 4 points or flat: add the farthest point instead
            dist = np.min(np.linalg.norm(points[:, None] - points[chosen][None], axis=-1), axis=1)
            chosen.append(int(dist.argmax()))
            continue
        outside = (points @ planes[:, :3].T + planes[:, 3]).max(axis=1)
        i = int(outside.argmax())
        if outside[i] <= 1e-9:
            break
        chosen.append(i)
    return points[chosen]


def convex_piece(points: np.ndarray, max_vertices: int) -> trimesh.Trimesh:
    """Convex hull of ``points`` with at most ``max_vertices`` vertices."""
    hull = trimesh.convex.convex_hull(np.asarray(points, dtype=np.float64))
    if len(hull.vertices) > max_vertices:
        hull = trimesh.convex.convex_hull(_cap_vertices(np.asarray(hull.vertices), max_vertices))
    return hull


def limit_pieces(pieces: list[trimesh.Trimesh], max_pieces: int, max_vertices: int) -> list[trimesh.Trimesh]:
    """Merge pieces until at most ``max_pieces`` remain: the smallest piece goes into the partner whose
    merged hull adds the least volume (nothing is dropped, so the union still covers the mesh)."""
    pieces = list(pieces)
    while len(pieces) > max_pieces:
        i = int(np.argmin([p.volume for p in pieces]))
        small = pieces.pop(i)
        costs = []
        for p in pieces:
            merged = trimesh.convex.convex_hull(np.vstack([small.vertices, p.vertices]))
            costs.append(merged.volume - p.volume - small.volume)
        j = int(np.argmin(costs))
        pieces[j] = convex_piece(np.vstack([small.vertices, pieces[j].vertices]), max_vertices)
    return pieces


def _near_convex(mesh: trimesh.Trimesh, ratio: float) -> bool:
    """True if the convex hull's volume is at most ``ratio`` x the mesh volume (ratio <= 0: never)."""
    return ratio > 0 and mesh.is_watertight and mesh.convex_hull.volume <= ratio * mesh.volume


def _run_coacd(mesh: trimesh.Trimesh, cfg: DecomposeCfg) -> list[trimesh.Trimesh]:
    import coacd

    coacd.set_log_level("error")
    parts = coacd.run_coacd(
        coacd.Mesh(np.asarray(mesh.vertices), np.asarray(mesh.faces)),
        threshold=cfg.threshold, max_convex_hull=cfg.max_pieces, preprocess_mode=cfg.preprocess_mode,
        preprocess_resolution=cfg.preprocess_resolution, resolution=cfg.resolution, mcts_nodes=cfg.mcts_nodes,
        mcts_iterations=cfg.mcts_iterations, mcts_max_depth=cfg.mcts_max_depth, merge=cfg.merge,
        decimate=False, seed=cfg.seed,  # vertex cap: convex_piece (keeps the bbox; CoACD's does not)
    )
    return [convex_piece(v, cfg.max_hull_vertices) for v, _ in parts if len(v) >= 4]


def _write_obj(path: Path, mesh: trimesh.Trimesh) -> None:
    lines = [f"v {x:.9g} {y:.9g} {z:.9g}" for x, y, z in mesh.vertices]
    lines += [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in mesh.faces]
    path.write_text("\n".join(lines) + "\n")


def _read_obj(path: Path) -> trimesh.Trimesh:
    verts, faces = [], []
    for line in path.read_text().splitlines():
        if line.startswith("v "):
            verts.append([float(t) for t in line.split()[1:4]])
        elif line.startswith("f "):
            faces.append([int(t.split("/")[0]) - 1 for t in line.split()[1:4]])
    return trimesh.Trimesh(np.array(verts), np.array(faces), process=False)


# ------------------------------------------------------------------------------------------ decompose


@dataclass(frozen=True)
class Decomposition:
    """Result of :func:`decompose`: piece files (OBJ, object frame) and how they were made."""

    name: str
    paths: tuple[Path, ...]
    params_hash: str
    seconds: float  # time of the run that produced the cache
    cached: bool  # True if this call reused the cache

    def meshes(self) -> list[trimesh.Trimesh]:
        return [_read_obj(p) for p in self.paths]


def decompose(name: str, cfg: DecomposeCfg | None = None, *, force: bool = False) -> Decomposition:
    """Convex pieces of object ``name`` (<= ``cfg.max_pieces``, each a hull of <= ``max_hull_vertices``)."""
    cfg = default_cfg().decompose if cfg is None else cfg
    key = params_hash(name, cfg)
    folder = cache_dir("objects", name, cfg.method)
    meta_path = folder / "meta.json"
    if not force and meta_path.is_file():
        try:
            meta = json.loads(meta_path.read_text())
            paths = tuple(folder / f for f in meta["pieces"])
            if meta.get("params_hash") == key and all(p.is_file() for p in paths):
                return Decomposition(name, paths, key, float(meta["seconds"]), cached=True)
        except (ValueError, KeyError, TypeError):
            pass  # unreadable meta: rebuild
    meta_path.unlink(missing_ok=True)
    for old in folder.glob("piece_*.obj"):
        old.unlink()

    t0 = time.perf_counter()
    mesh = load_mesh(name, repair=cfg.repair)
    single = bool(cfg.method == "hull" or _near_convex(mesh, cfg.convex_volume_ratio))
    if single:
        pieces = [convex_piece(mesh.vertices, cfg.max_hull_vertices)]
    else:
        pieces = _run_coacd(mesh, cfg)
        if not pieces:
            raise AssetError(f"CoACD returned no convex piece for object {name!r}")
        pieces = limit_pieces(pieces, cfg.max_pieces, cfg.max_hull_vertices)
    seconds = time.perf_counter() - t0

    names = [f"piece_{i:02d}.obj" for i in range(len(pieces))]
    for fname, piece in zip(names, pieces):
        _write_obj(folder / fname, piece)
    meta = {"object": name, "params_hash": key, "method": cfg.method, "single_hull": single, "pieces": names,
            "piece_count": len(pieces), "vertices": [len(p.vertices) for p in pieces], "seconds": round(seconds, 3),
            "params": dataclasses.asdict(cfg), "pipeline_version": PIPELINE_VERSION}
    tmp = meta_path.with_suffix(".tmp")
    tmp.write_text(json.dumps(meta, indent=1))
    tmp.replace(meta_path)
    return Decomposition(name, tuple(folder / f for f in names), key, seconds, cached=False)


# ------------------------------------------------------------------------------------------ mass props


@dataclass(frozen=True)
class MassProperties:
    """Mass (kg), centre of mass and inertia about it (kg m^2, object-frame axes)."""

    mass: float
    com: np.ndarray  # (3,)
    inertia: np.ndarray  # (3, 3)
    volume: float  # m^3 of the solid the inertia was computed from
    source: str  # "mesh" (watertight, repaired mesh) or "convex_hull" (fallback for an open mesh)

    def fullinertia(self) -> list[float]:
        """MuJoCo order: ixx, iyy, izz, ixy, ixz, iyz."""
        i = self.inertia
        return [float(i[0, 0]), float(i[1, 1]), float(i[2, 2]), float(i[0, 1]), float(i[0, 2]), float(i[1, 2])]


def mass_properties(name: str, cfg: MassCfg | None = None, *, repair: bool = True,
                    scale: float = 1.0) -> MassProperties:
    """Uniform-density mass properties of the (repaired) mesh, scaled to the configured mass.

    ``mode: fixed`` gives every object ``mass_kg`` (0.1 kg, as the paper's URDFs); ``density`` uses
    ``density_kg_m3`` x volume; a drop-in object's own ``mass_kg`` or ``density_kg_m3`` (its ``object.yaml``)
    replaces either. A mesh that is still open after repair uses its convex hull. ``scale`` sizes the mesh
    uniformly about its frame origin first (object-scale randomization).
    """
    cfg = default_cfg().mass if cfg is None else cfg
    info = object_info(name)
    mesh = load_mesh(name, repair=repair)
    if scale != 1.0:
        mesh = mesh.copy()
        mesh.apply_scale(scale)
    source = "mesh"
    if not (mesh.is_watertight and mesh.volume > 0):
        mesh, source = mesh.convex_hull, "convex_hull"
    volume = float(mesh.volume)
    if info.mass_kg is not None:  # a drop-in object's own mass or density wins over cfg's
        mass = info.mass_kg
    elif info.density_kg_m3 is not None:
        mass = info.density_kg_m3 * volume
    else:
        mass = cfg.mass_kg if cfg.mode == "fixed" else cfg.density_kg_m3 * volume
    inertia = np.asarray(mesh.moment_inertia, dtype=np.float64) * (mass / volume)  # density-1 tensor, scaled
    return MassProperties(mass=float(mass), com=np.asarray(mesh.center_mass, dtype=np.float64),
                          inertia=inertia, volume=volume, source=source)
