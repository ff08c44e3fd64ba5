"""The object catalog (names, metadata, named sets), the repaired mesh, and ``cfg/objects.yaml``.

The asset pack lists the YCB objects in ``objects/ycb/objects.json``; each mesh is ``objects/ycb/<name>/mesh.stl``
(metres, base_link frame, z up, resting on z = 0). Objects of the drop-in folder (:mod:`crossdex.objects.dropin`)
join them by name, every field derived from their mesh.
"""

from __future__ import annotations

import functools
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import trimesh

from crossdex.config import from_dict, read_yaml
from crossdex.errors import AssetError, ConfigError, UnknownNameError
from crossdex.objects import dropin
from crossdex.objects.meshfile import read_mesh
from crossdex.paths import CFG_DIR, asset_root
from crossdex.shipped import file_sha256

CONFIG_PATH = CFG_DIR / "objects.yaml"

# Named object sets; "ycb5" is the paper's 5-object evaluation set.
OBJECT_SETS: dict[str, tuple[str, ...]] = {
    "ycb5": ("006_mustard_bottle", "025_mug", "031_spoon", "054_softball", "065-j_cups"),
}


# ---------------------------------------------------------------------------------------------- config


@dataclass(frozen=True)
class DecomposeCfg:
    """Convex decomposition (CoACD parameters are passed through; see docs/objects.md)."""

    method: str = "coacd"  # coacd | hull (one convex hull, fast; tests)
    max_pieces: int = 16  # hard cap: CoACD max_convex_hull, then merge the smallest pieces
    max_hull_vertices: int = 64  # per piece: the hull's vertices in quickhull order (keeps the bbox)
    repair: bool = True  # drop zero-volume sliver components so every mesh is watertight
    convex_volume_ratio: float = 1.06  # hull volume <= ratio x mesh volume: one hull, no CoACD (0: off)
    threshold: float = 0.08  # CoACD concavity threshold (lower: more, finer pieces; slower)
    preprocess_mode: str = "auto"  # auto | on | off (manifold remeshing; skipped for manifold input)
    preprocess_resolution: int = 50
    resolution: int = 1000  # surface samples for the concavity metric
    mcts_nodes: int = 10
    mcts_iterations: int = 50
    mcts_max_depth: int = 2
    merge: bool = True
    seed: int = 0


@dataclass(frozen=True)
class MassCfg:
    """Object mass: ``fixed`` (paper: 0.1 kg for every object) or ``density`` x mesh volume."""

    mode: str = "fixed"  # fixed | density
    mass_kg: float = 0.1
    density_kg_m3: float = 400.0


@dataclass(frozen=True)
class MjcfCfg:
    """How :func:`crossdex.objects.mjcf.add_object_body` builds the body."""

    body_name: str = "object"
    friction: tuple[float, ...] = (1.0, 0.005, 0.0001)
    condim: int = 3
    contype: int = 1
    conaffinity: int = 1
    collision_group: int = 3
    visual_group: int = 2
    visual: bool = True  # add the full mesh.stl as a non-colliding visual geom
    maxhullvert: int = -1  # MuJoCo's cap on the hull of each piece (-1: none; pieces are <= 64 already)
    rgba: tuple[float, ...] = (0.8, 0.55, 0.3, 1.0)


@dataclass(frozen=True)
class PointsCfg:
    n: int = 4096
    seed: int = 0


@dataclass(frozen=True)
class ObjectsCfg:
    """``cfg/objects.yaml``."""

    objects: str = "all"  # default set built by crossdex objects
    decompose: DecomposeCfg = field(default_factory=DecomposeCfg)
    mass: MassCfg = field(default_factory=MassCfg)
    mjcf: MjcfCfg = field(default_factory=MjcfCfg)
    points: PointsCfg = field(default_factory=PointsCfg)


def _choice(where: str, value: str, valid: tuple[str, ...]) -> None:
    if value not in valid:
        raise ConfigError(f"{where}: {value!r} is not one of {', '.join(valid)}")


def load_objects_cfg(path: Path | None = None) -> ObjectsCfg:
    """Read ``cfg/objects.yaml`` (or ``path``); unknown keys raise :class:`ConfigError` naming the valid ones."""
    path = CONFIG_PATH if path is None else Path(path)
    cfg = from_dict(ObjectsCfg, read_yaml(path), where=path.name)
    _choice(f"{path.name}: decompose.method", cfg.decompose.method, ("coacd", "hull"))
    _choice(f"{path.name}: decompose.preprocess_mode", cfg.decompose.preprocess_mode, ("auto", "on", "off"))
    _choice(f"{path.name}: mass.mode", cfg.mass.mode, ("fixed", "density"))
    if cfg.decompose.max_pieces < 1 or cfg.decompose.max_hull_vertices < 4:
        raise ConfigError(f"{path.name}: decompose.max_pieces must be >= 1 and max_hull_vertices >= 4")
    if len(cfg.mjcf.friction) != 3 or len(cfg.mjcf.rgba) != 4:
        raise ConfigError(f"{path.name}: mjcf.friction needs 3 values and mjcf.rgba 4")
    return cfg


@functools.cache
def default_cfg() -> ObjectsCfg:
    """The repository's ``cfg/objects.yaml`` (read once)."""
    return load_objects_cfg()


# --------------------------------------------------------------------------------------------- catalog


@dataclass(frozen=True)
class ObjectInfo:
    """Metadata of one object (lengths in metres, object = base_link frame): a YCB object's from ``objects.json``,
    a drop-in object's derived from its mesh."""

    name: str
    mesh_path: Path
    bbox_min: tuple[float, float, float]
    bbox_max: tuple[float, float, float]
    extents: tuple[float, float, float]
    watertight: bool  # of the mesh as stored (see load_mesh for the repaired one)
    volume: float | None  # m^3, watertight meshes only
    com: tuple[float, float, float]  # YCB: URDF inertial origin (the pack's placeholder); drop-in: the mesh's
    pack_mass_kg: float  # YCB: 0.1 placeholder for every object; drop-in: its mass_kg, else density x volume
    faces: int
    mass_kg: float | None = None  # a drop-in object's own mass (object.yaml), used instead of cfg's mass
    density_kg_m3: float | None = None  # a drop-in object's own density (object.yaml), likewise
    dropin: bool = False  # from the drop-in folder


def _ycb_dir() -> Path:
    return asset_root(check=False) / "objects" / "ycb"


@functools.cache
def _read_catalog(json_path: Path) -> dict[str, dict[str, Any]]:
    if not json_path.is_file():
        raise AssetError(f"object metadata {json_path} not found (see docs/assets.md; set CROSSDEX_ASSETS)")
    try:
        entries = json.loads(json_path.read_text())["objects"]
        return {e["name"]: e for e in entries}
    except (ValueError, KeyError, TypeError) as exc:
        raise AssetError(f"object metadata {json_path} is malformed: {exc}") from exc


def _catalog() -> dict[str, dict[str, Any]]:
    return _read_catalog(_ycb_dir() / "objects.json")


def _dropins() -> dict[str, Path]:
    return dropin.dropin_folders(taken={*_catalog(), *OBJECT_SETS})


def object_names() -> list[str]:
    """All object names, sorted: the asset pack's and the drop-in folder's."""
    return sorted([*_catalog(), *_dropins()])


def _info(name: str, e: dict[str, Any], mesh_path: Path, **extra: Any) -> ObjectInfo:
    def vec(key: str) -> tuple[float, float, float]:
        return tuple(float(v) for v in e[key])  # type: ignore[return-value]

    return ObjectInfo(name=name, mesh_path=mesh_path, bbox_min=vec("bbox_min_m"), bbox_max=vec("bbox_max_m"),
                      extents=vec("extents_m"), watertight=bool(e["watertight"]),
                      volume=None if e.get("volume_m3") is None else float(e["volume_m3"]), com=vec("com_xyz_m"),
                      pack_mass_kg=float(e["mass_kg"]), faces=int(e["faces"]), **extra)


def _dropin_info(name: str, folder: Path) -> ObjectInfo:
    mesh_path = dropin.dropin_mesh(name, folder)
    own = dropin.dropin_cfg(folder)
    fields = dropin.derived_fields(name, mesh_path)
    volume = fields["volume_m3"]
    if own.mass_kg is not None:
        mass = own.mass_kg
    else:  # the hull's volume for an open mesh, as mass_properties
        solid = volume if volume is not None else float(read_mesh(mesh_path).convex_hull.volume)
        mass = (own.density_kg_m3 or default_cfg().mass.density_kg_m3) * solid
    return _info(name, {**fields, "mass_kg": mass}, mesh_path, mass_kg=own.mass_kg,
                 density_kg_m3=own.density_kg_m3, dropin=True)


def object_info(name: str) -> ObjectInfo:
    """Metadata of ``name``; unknown names raise :class:`UnknownNameError`, a missing mesh :class:`AssetError`."""
    catalog = _catalog()
    if name not in catalog:
        dropins = _dropins()
        if name in dropins:
            return _dropin_info(name, dropins[name])
        raise UnknownNameError("object", name, [*catalog, *dropins])
    e = catalog[name]
    mesh_path = _ycb_dir() / e["mesh"]
    if not mesh_path.is_file():
        raise AssetError(f"mesh of object {name!r} not found: {mesh_path}")
    return _info(name, e, mesh_path)


def object_set_names() -> list[str]:
    return sorted([*OBJECT_SETS, "all"])


def resolve_objects(spec: str | list[str] | tuple[str, ...]) -> list[str]:
    """``"all"``, a set name (``"ycb5"``) or comma-separated object names -> validated list of names."""
    if isinstance(spec, str):
        if spec == "all":
            return object_names()
        if spec in OBJECT_SETS:
            return list(OBJECT_SETS[spec])
        spec = [s.strip() for s in spec.split(",") if s.strip()]
    names = list(dict.fromkeys(spec))
    valid = object_names()
    for name in names:
        if name not in valid:
            raise UnknownNameError("object", name, [*valid, *object_set_names()])
    return names


def resolve_scene_objects(spec: str) -> list[str]:
    """:func:`resolve_objects`, or ``["box"]`` for ``"box"`` (the primitive cube of tests and benchmarks)."""
    return ["box"] if spec == "box" else resolve_objects(spec)


# ------------------------------------------------------------------------------------------------ mesh


def mesh_sha256(name: str) -> str:
    """Content hash of the object's mesh file (part of every cache key)."""
    return file_sha256(object_info(name).mesh_path)


def load_mesh(name: str, repair: bool = True) -> trimesh.Trimesh:
    """The object mesh in its frame; ``repair`` drops zero-volume components
    (:func:`crossdex.objects.meshfile.read_mesh`, docs/objects.md)."""
    return read_mesh(object_info(name).mesh_path, repair=repair)


def mesh_bounds(name: str) -> np.ndarray:
    """(2, 3) axis-aligned bounds of the repaired mesh."""
    return np.asarray(load_mesh(name).bounds)
