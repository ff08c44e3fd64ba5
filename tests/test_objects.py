"""crossdex.objects: catalog, decomposition cache, mass properties, point clouds, MuJoCo bodies (CPU, fast)."""

from __future__ import annotations

import dataclasses
import json

import mujoco
import numpy as np
import pytest
import torch
import trimesh

from crossdex.errors import AssetError, ConfigError, UnknownNameError
from crossdex.objects import (
    OBJECT_SETS,
    add_object_body,
    decompose,
    default_cfg,
    load_mesh,
    load_objects_cfg,
    mass_properties,
    object_info,
    object_names,
    object_spec,
    resolve_objects,
    sample_points,
    surface_point_cloud,
)
from crossdex.objects.decompose import convex_piece, limit_pieces
from crossdex.paths import asset_root, cache_dir

HULL = dataclasses.replace(default_cfg().decompose, method="hull")
SMALL = "031_spoon"  # CoACD takes ~2 s on it (3 pieces)


@pytest.fixture(scope="module", autouse=True)
def empty_cache(tmp_path_factory):
    """Every test in this module starts from an empty build cache (as on a clean checkout)."""
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("CROSSDEX_CACHE", str(tmp_path_factory.mktemp("cache")))
        yield


def test_names_and_sets():
    names = object_names()
    pack = {e["name"] for e in json.loads((asset_root() / "objects/ycb/objects.json").read_text())["objects"]}
    assert pack <= set(names) and names == sorted(names)  # the pack's objects, and any drop-in ones
    assert resolve_objects("all") == names
    assert resolve_objects("ycb5") == list(OBJECT_SETS["ycb5"]) == [
        "006_mustard_bottle", "025_mug", "031_spoon", "054_softball", "065-j_cups"]
    assert resolve_objects("025_mug, 031_spoon") == ["025_mug", "031_spoon"]
    info = object_info("025_mug")
    assert info.mesh_path.is_file() and info.extents[2] > 0.05 and info.pack_mass_kg == 0.1


def test_unknown_object_lists_valid_names():
    with pytest.raises(UnknownNameError) as exc:
        object_info("999_teapot")
    assert "999_teapot" in str(exc.value) and "025_mug" in str(exc.value)
    with pytest.raises(UnknownNameError, match="ycb5"):
        resolve_objects("025_mug,nope")


def test_missing_mesh_raises_asset_error(tmp_path, monkeypatch):
    ycb = tmp_path / "objects" / "ycb"
    ycb.mkdir(parents=True)
    entry = {"name": "900_ghost", "mesh": "900_ghost/mesh.stl", "mass_kg": 0.1, "com_xyz_m": [0, 0, 0],
             "watertight": True, "volume_m3": 1e-4, "bbox_min_m": [0, 0, 0], "bbox_max_m": [1, 1, 1],
             "extents_m": [1, 1, 1], "faces": 12}
    (ycb / "objects.json").write_text(json.dumps({"objects": [entry]}))
    monkeypatch.setenv("CROSSDEX_ASSETS", str(tmp_path))
    monkeypatch.setenv("CROSSDEX_CACHE", str(tmp_path / "cache"))
    assert object_names() == ["900_ghost"]
    with pytest.raises(AssetError, match=r"900_ghost/mesh\.stl"):
        object_info("900_ghost")
    monkeypatch.setenv("CROSSDEX_ASSETS", str(tmp_path / "nowhere"))
    with pytest.raises(AssetError, match="objects.json"):
        object_names()


def test_config_unknown_key(tmp_path):
    path = tmp_path / "objects.yaml"
    path.write_text("decompose:\n  treshold: 0.1\n")
    with pytest.raises(ConfigError, match=r"'treshold'.*threshold"):
        load_objects_cfg(path)
    path.write_text("mass:\n  mode: guess\n")
    with pytest.raises(ConfigError, match="fixed, density"):
        load_objects_cfg(path)
    assert load_objects_cfg() == default_cfg()


def test_repair_makes_meshes_watertight():
    for name in OBJECT_SETS["ycb5"]:
        raw, fixed = load_mesh(name, repair=False), load_mesh(name)
        assert fixed.is_watertight and fixed.volume > 0
        assert np.abs(fixed.bounds - raw.bounds).max() < 1e-3


def _check_pieces(name: str, pieces: list[trimesh.Trimesh], tol: float) -> None:
    assert 1 <= len(pieces) <= 16
    for p in pieces:
        assert p.is_convex and len(p.vertices) <= 64
    union = np.vstack([p.vertices for p in pieces])
    bounds = load_mesh(name).bounds
    assert np.abs(union.min(0) - bounds[0]).max() < tol and np.abs(union.max(0) - bounds[1]).max() < tol


def test_hull_decomposition_and_cache():
    d = decompose("025_mug", HULL)
    assert not d.cached and len(d.paths) == 1
    _check_pieces("025_mug", d.meshes(), tol=1e-6)  # extreme points are kept: exact bbox
    again = decompose("025_mug", HULL)
    assert again.cached and again.params_hash == d.params_hash
    meta = json.loads((d.paths[0].parent / "meta.json").read_text())
    assert meta["piece_count"] == 1 and meta["params_hash"] == d.params_hash
    other = decompose("025_mug", dataclasses.replace(HULL, max_hull_vertices=32))
    assert not other.cached and other.params_hash != d.params_hash and len(other.meshes()[0].vertices) <= 32


def test_coacd_small_object():
    d = decompose(SMALL)  # the configured CoACD parameters
    _check_pieces(SMALL, d.meshes(), tol=3e-3)
    assert decompose(SMALL).cached


def test_limit_pieces_merges_smallest():
    rng = np.random.default_rng(0)
    pieces = [convex_piece(rng.normal(size=(30, 3)) * s + c, 64)
              for s, c in [(1.0, 0), (0.1, 5), (0.2, -5), (0.5, 10)]]
    merged = limit_pieces(pieces, 2, 64)
    assert len(merged) == 2 and all(p.is_convex and len(p.vertices) <= 64 for p in merged)
    lo, hi = np.vstack([p.vertices for p in pieces]).min(0), np.vstack([p.vertices for p in pieces]).max(0)
    union = np.vstack([p.vertices for p in merged])
    np.testing.assert_allclose(union.min(0), lo)
    np.testing.assert_allclose(union.max(0), hi)


def test_mass_properties():
    fixed = mass_properties("025_mug")
    assert fixed.mass == pytest.approx(0.1) and fixed.source == "mesh"
    assert np.all(np.linalg.eigvalsh(fixed.inertia) > 0)
    dens = mass_properties("025_mug", dataclasses.replace(default_cfg().mass, mode="density"))
    assert dens.mass == pytest.approx(400.0 * dens.volume)
    np.testing.assert_allclose(dens.inertia / dens.mass, fixed.inertia / fixed.mass, rtol=1e-9)


def _surface_distance_bound(mesh: trimesh.Trimesh, points: np.ndarray, k: int = 16) -> np.ndarray:
    """Upper bound of each point's distance to the mesh: the closest of its k nearest-centroid triangles.
    (trimesh.proximity needs rtree, which is not a dependency.)"""
    from scipy.spatial import cKDTree

    points = np.asarray(points, dtype=np.float64)
    _, idx = cKDTree(mesh.triangles_center).query(points, k=k)
    tri = mesh.triangles[idx.ravel()]
    closest = trimesh.triangles.closest_point(tri, np.repeat(points, k, axis=0))
    return np.linalg.norm(closest - np.repeat(points, k, axis=0), axis=1).reshape(-1, k).min(axis=1)


def test_point_cloud():
    name = "025_mug"
    pts = surface_point_cloud(name)
    assert pts.shape == (4096, 3) and pts.dtype == np.float32
    assert _surface_distance_bound(load_mesh(name), pts[::4]).max() < 1e-3
    np.testing.assert_array_equal(pts, surface_point_cloud(name))  # cached
    path = cache_dir("objects", name) / "points_4096.npz"
    assert path.is_file()
    path.unlink()
    np.testing.assert_array_equal(pts, surface_point_cloud(name))  # resampled: same seed, same points
    assert not np.array_equal(pts, surface_point_cloud(name, seed=1))


def test_sample_points():
    cloud = torch.arange(4096 * 3, dtype=torch.float32).reshape(4096, 3)
    a = sample_points(cloud, 512, torch.Generator().manual_seed(0))
    b = sample_points(cloud, 512, torch.Generator().manual_seed(0))
    assert a.shape == (512, 3) and torch.equal(a, b)
    assert len(torch.unique(a[:, 0])) == 512  # without replacement
    batched = sample_points(cloud.expand(4, -1, -1), 64)
    assert batched.shape == (4, 64, 3) and not torch.equal(batched[0], batched[1])


@pytest.mark.parametrize("name,method", [("025_mug", "hull"), (SMALL, "coacd")])
def test_object_spec_rests_on_plane(name, method):
    dcfg = HULL if method == "hull" else None
    model = object_spec(name, height=0.001, decompose_cfg=dcfg).compile()
    body = model.body("object")
    n_col = len(decompose(name, dcfg).paths)
    geoms = [model.geom(i) for i in range(model.ngeom) if model.geom_bodyid[i] == body.id]
    assert len(geoms) == n_col + 1
    assert sum(int(g.contype[0] == 0 and g.conaffinity[0] == 0) for g in geoms) == 1
    assert body.mass[0] == pytest.approx(0.1)
    props = mass_properties(name)
    np.testing.assert_allclose(np.sort(body.inertia), np.sort(np.linalg.eigvalsh(props.inertia)), rtol=1e-6)

    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    z0 = data.qpos[2]
    for _ in range(int(2.0 / model.opt.timestep)):
        mujoco.mj_step(model, data)
    assert abs(data.qpos[2] - z0) < 5e-3
    assert np.abs(data.qvel).max() < 0.05


def test_add_object_body_twice_shares_meshes():
    spec = mujoco.MjSpec()
    add_object_body(spec, "025_mug", body_name="a", decompose_cfg=HULL)
    add_object_body(spec, "025_mug", body_name="b", pos=(0.3, 0, 0), decompose_cfg=HULL)
    model = spec.compile()
    assert model.nmesh == 2 and model.nbody == 3
    with pytest.raises(ConfigError, match="spec="):
        add_object_body(spec.worldbody, "025_mug", body_name="c", decompose_cfg=HULL)
