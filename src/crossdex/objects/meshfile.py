"""Read an object mesh file (STL or OBJ, the formats MuJoCo loads) and repair it into a watertight solid."""

from __future__ import annotations

from pathlib import Path

import trimesh

from crossdex.errors import AssetError

MESH_SUFFIXES = (".stl", ".obj")


def read_mesh(path: Path, repair: bool = True) -> trimesh.Trimesh:
    """The mesh of ``path``; ``repair`` drops zero-volume components (see docs/objects.md).

    The 12 pack meshes flagged non-watertight are a watertight body plus 1-3 two-triangle slivers
    (a decimation artefact that shares an edge with the body); without them every mesh is watertight.
    """
    if path.suffix.lower() not in MESH_SUFFIXES:
        raise AssetError(f"mesh {path} is not one of {', '.join(MESH_SUFFIXES)}")
    try:
        mesh = trimesh.load_mesh(path, file_type=path.suffix.lower()[1:], process=True)
    except Exception as exc:  # trimesh raises many types on bad files
        raise AssetError(f"mesh {path} could not be read: {exc}") from exc
    if isinstance(mesh, trimesh.Scene):  # an OBJ with several objects
        mesh = mesh.to_geometry() if mesh.geometry else None
    if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
        raise AssetError(f"mesh {path} holds no triangles")
    if repair and not mesh.is_watertight:
        parts = mesh.split(only_watertight=False)
        keep = [p for p in parts if len(p.faces) >= 4 and abs(p.volume) > 1e-12]
        if keep:
            fixed = trimesh.util.concatenate(keep) if len(keep) > 1 else keep[0]
            fixed.merge_vertices()
            if fixed.is_winding_consistent and fixed.volume < 0:
                fixed.invert()
            mesh = fixed
    return mesh
