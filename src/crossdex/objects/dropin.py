"""Objects added by their mesh alone: the drop-in folder (docs/objects.md, "Adding an object").

Layout: ``$CROSSDEX_OBJECTS`` (default ``<asset root>/objects/custom``) holds one folder per object, named as the
object, with ``mesh.stl`` or ``mesh.obj`` (metres, z up, resting on z = 0, the object frame) and optionally
``object.yaml`` with ``mass_kg`` or ``density_kg_m3``. Every catalogue field is derived from the mesh
(:func:`derived_fields`: bounding box, extents, centre of mass, volume, watertight flag, face count), cached in
``cache_dir("objects", name)/info.json`` under the mesh file's sha256, so an edited mesh is measured again.
"""

from __future__ import annotations

import json
import math
import os
import re
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from crossdex.config import from_dict, read_yaml
from crossdex.errors import AssetError, ConfigError
from crossdex.objects.meshfile import MESH_SUFFIXES, read_mesh
from crossdex.paths import asset_root, cache_dir
from crossdex.shipped import atomic_write, file_sha256

NAME_PATTERN = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.-]*")
RESERVED = ("all", "box")  # names the object arguments give another meaning
EXTENT_RANGE_M = (0.005, 1.0)  # an object's largest side; outside it the mesh is likely not in metres
BASE_TOLERANCE_M = 0.005  # how far the lowest point may sit from z = 0
DERIVE_VERSION = 1  # bump when derived_fields changes its output for the same mesh


@dataclass(frozen=True)
class DropInCfg:
    """``object.yaml`` of a drop-in object: at most one of a mass and a density (else ``cfg/objects.yaml``'s
    ``mass``: mode fixed gives every object ``mass_kg``, mode density ``density_kg_m3`` x volume)."""

    mass_kg: float | None = None
    density_kg_m3: float | None = None


def dropin_root() -> Path:
    """The drop-in folder: ``CROSSDEX_OBJECTS``, else ``<asset root>/objects/custom``."""
    value = os.environ.get("CROSSDEX_OBJECTS")
    return Path(value).expanduser().resolve() if value else asset_root(check=False) / "objects" / "custom"


def dropin_folders(taken: set[str] | frozenset[str] = frozenset()) -> dict[str, Path]:
    """Name -> folder of every drop-in object; a folder whose name is not a valid object name, or is ``taken``
    (by the asset pack or a set), is skipped with a warning naming it."""
    root = dropin_root()
    if not root.is_dir():
        return {}
    found = {}
    for folder in sorted(p for p in root.iterdir() if p.is_dir() and not p.name.startswith(".")):
        name = folder.name
        if not NAME_PATTERN.fullmatch(name) or name in RESERVED or name in taken:
            why = ("is taken by the asset pack or an object set" if name in taken else
                   f"is reserved ({', '.join(RESERVED)})" if name in RESERVED else
                   "is not a valid object name (letters, digits, '_', '.', '-'; starting with a letter or digit)")
            warnings.warn(f"drop-in object folder {folder} skipped: its name {name!r} {why}", stacklevel=2)
            continue
        found[name] = folder
    return found


def dropin_mesh(name: str, folder: Path) -> Path:
    """The one mesh file of a drop-in object."""
    meshes = [folder / f"mesh{s}" for s in MESH_SUFFIXES if (folder / f"mesh{s}").is_file()]
    if len(meshes) != 1:
        names = " or ".join(f"mesh{s}" for s in MESH_SUFFIXES)
        found = "none" if not meshes else ", ".join(p.name for p in meshes)
        raise AssetError(f"drop-in object {name!r} ({folder}) needs exactly one of {names}; found {found}")
    return meshes[0]


def _positive(value: float | None, key: str, where: str) -> None:
    if value is not None and not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
        raise ConfigError(f"{where}: {key} {value!r} must be a positive number")


def dropin_cfg(folder: Path) -> DropInCfg:
    """A drop-in object's ``object.yaml`` (all defaults without one); unknown keys and bad values are errors."""
    path = folder / "object.yaml"
    if not path.is_file():
        return DropInCfg()
    where = str(path)
    cfg = from_dict(DropInCfg, read_yaml(path), where=where)
    _positive(cfg.mass_kg, "mass_kg", where)
    _positive(cfg.density_kg_m3, "density_kg_m3", where)
    if cfg.mass_kg is not None and cfg.density_kg_m3 is not None:
        raise ConfigError(f"{where}: give mass_kg or density_kg_m3, not both")
    return cfg


def _measure(mesh_path: Path) -> dict[str, Any]:
    raw = read_mesh(mesh_path, repair=False)
    solid = read_mesh(mesh_path)
    closed = bool(solid.is_watertight and solid.volume > 0)
    body = solid if closed else solid.convex_hull
    lo, hi = solid.bounds
    return {"bbox_min_m": lo.tolist(), "bbox_max_m": hi.tolist(), "extents_m": (hi - lo).tolist(),
            "watertight": bool(raw.is_watertight), "volume_m3": float(solid.volume) if closed else None,
            "com_xyz_m": body.center_mass.tolist(), "faces": int(len(raw.faces))}


def _check_frame(name: str, mesh_path: Path, fields: dict[str, Any]) -> None:
    largest, (lo, hi) = max(fields["extents_m"]), EXTENT_RANGE_M
    if not lo <= largest <= hi:
        raise AssetError(f"drop-in object {name!r}: {mesh_path.name} is {largest:.4g} across, outside {lo}-{hi}: "
                         "meshes are in metres")
    base = fields["bbox_min_m"][2]
    if abs(base) > BASE_TOLERANCE_M:
        raise AssetError(f"drop-in object {name!r}: the lowest point of {mesh_path.name} is at z = {base:.4f} m; "
                         f"the object frame rests on z = 0 (within {BASE_TOLERANCE_M * 1000:.0f} mm, z up)")


def derived_fields(name: str, mesh_path: Path) -> dict[str, Any]:
    """The catalogue fields of a drop-in mesh (``objects.json``'s keys: ``bbox_min_m``, ``bbox_max_m``,
    ``extents_m``, ``watertight``, ``volume_m3``, ``com_xyz_m``, ``faces``), measured once per mesh content."""
    sha = file_sha256(mesh_path)
    stamp = cache_dir("objects", name) / "info.json"
    try:
        cached = json.loads(stamp.read_text())
        if cached.get("mesh_sha256") == sha and cached.get("version") == DERIVE_VERSION:
            return cached["fields"]
    except (OSError, ValueError, KeyError, AttributeError):
        pass  # missing or unreadable: measure
    fields = _measure(mesh_path)
    _check_frame(name, mesh_path, fields)
    record = json.dumps({"mesh_sha256": sha, "version": DERIVE_VERSION, "fields": fields}, indent=1)
    atomic_write(stamp, lambda tmp: tmp.write_text(record))
    return fields
