"""Objects added by mesh alone (crossdex.objects.dropin): every field derived, built with a tiny CoACD setting by
crossdex objects, then loaded by name in a scene; bad meshes and object.yaml files give one line (CPU)."""

from __future__ import annotations

import json

import mujoco
import numpy as np
import pytest
import trimesh

from conftest import command
from crossdex.errors import AssetError, ConfigError
from crossdex.objects import dropin as dropin_module
from crossdex.objects import mass_properties, object_info, object_names, resolve_objects
from crossdex.objects.mjcf import object_spec
from crossdex.paths import asset_root
from crossdex.scene.builder import build_scene_spec

TINY_COACD = """decompose:
  convex_volume_ratio: 0
  threshold: 0.5
  max_pieces: 4
  preprocess_mode: "off"
  resolution: 200
  mcts_nodes: 4
  mcts_iterations: 8
  mcts_max_depth: 1
"""


def add_mesh(root, name: str, extents=(0.04, 0.03, 0.05), lift: float | None = None, yaml: str = "",
             suffix: str = "stl") -> None:
    box = trimesh.creation.box(extents=extents)
    box.apply_translation((0.0, 0.0, extents[2] / 2 if lift is None else lift))
    (root / name).mkdir(parents=True)
    box.export(root / name / f"mesh.{suffix}")
    if yaml:
        (root / name / "object.yaml").write_text(yaml)


@pytest.fixture
def dropin(tmp_path, monkeypatch):
    monkeypatch.setenv("CROSSDEX_OBJECTS", str(tmp_path / "objects"))
    monkeypatch.setenv("CROSSDEX_CACHE", str(tmp_path / "cache"))
    return tmp_path / "objects"


def test_a_mesh_becomes_an_object_usable_by_name(dropin, tmp_path, capsys):
    add_mesh(dropin, "tiny_box", yaml="mass_kg: 0.25\n")
    pack = [e["name"] for e in json.loads((asset_root() / "objects/ycb/objects.json").read_text())["objects"]]
    assert object_names() == sorted([*pack, "tiny_box"]) and resolve_objects("tiny_box") == ["tiny_box"]
    info = object_info("tiny_box")
    assert info.dropin and info.watertight and info.faces == 12 and info.mass_kg == 0.25
    np.testing.assert_allclose(info.extents, (0.04, 0.03, 0.05), atol=1e-9)
    np.testing.assert_allclose(info.com, (0.0, 0.0, 0.025), atol=1e-9)
    assert info.volume == pytest.approx(6e-5) and mass_properties("tiny_box").mass == 0.25
    assert (tmp_path / "cache" / "objects" / "tiny_box" / "info.json").is_file()  # measured once per mesh

    (tmp_path / "tiny.yaml").write_text(TINY_COACD)
    build = command("objects")
    assert build(["--objects", "tiny_box", "--jobs", "1", "--cfg", str(tmp_path / "tiny.yaml"),
                       "--out", str(tmp_path / "results")]) == 0
    out = capsys.readouterr().out
    assert "tiny_box                     drop-in mesh.stl: 0.040 x 0.030 x 0.050 m, 60.0 cm^3" in out
    assert "12 faces, watertight, 0.25 kg" in out and "1 objects" in out
    built = tmp_path / "cache" / "objects" / "tiny_box"
    assert json.loads((built / "coacd" / "meta.json").read_text())["single_hull"] is False  # CoACD ran
    assert (built / "points_4096.npz").is_file()

    model = object_spec("tiny_box").compile()  # by name, with cfg/objects.yaml's settings
    assert model.body("object").mass[0] == pytest.approx(0.25)
    spec, _ = build_scene_spec("inspire", "tiny_box")
    data = mujoco.MjData(scene := spec.compile())
    mujoco.mj_step(scene, data)
    assert np.isfinite(data.qpos).all()


def test_density_override_and_an_edited_mesh(dropin, monkeypatch):
    measured = []
    measure = dropin_module._measure
    monkeypatch.setattr(dropin_module, "_measure", lambda path: measured.append(path.parent.name) or measure(path))
    add_mesh(dropin, "dense", yaml="density_kg_m3: 1000\n", suffix="obj")
    assert mass_properties("dense").mass == pytest.approx(0.06)  # 1000 kg/m^3 x 60 cm^3
    add_mesh(dropin, "plain")
    assert object_info("plain").mass_kg is None and mass_properties("plain").mass == 0.1  # cfg's fixed mass
    assert measured == ["dense", "plain"]  # once each: later calls read the stamp of the same mesh
    smaller = trimesh.creation.box(extents=(0.02, 0.02, 0.02)).apply_translation((0, 0, 0.01))
    smaller.export(dropin / "dense" / "mesh.obj")
    assert object_info("dense").extents == pytest.approx((0.02, 0.02, 0.02)) and measured[-1] == "dense"


@pytest.mark.parametrize("case, error, match", [
    (dict(extents=(40.0, 30.0, 50.0)), AssetError, r"'bad': mesh\.stl is 50 across, outside 0\.005-1\.0: meshes are "
                                                   r"in metres"),
    (dict(lift=0.0), AssetError, r"lowest point of mesh\.stl is at z = -0\.0250 m; the object frame rests on z = 0"),
    (dict(yaml="mass_kg: 0.2\ndensity_kg_m3: 500\n"), ConfigError, "give mass_kg or density_kg_m3, not both"),
    (dict(yaml="mass: 0.2\n"), ConfigError, r"'mass'.*mass_kg"),
    (dict(yaml="mass_kg: -1\n"), ConfigError, r"object\.yaml: mass_kg -1\.0 must be a positive number"),
])
def test_bad_dropins_give_one_line(dropin, case, error, match):
    add_mesh(dropin, "bad", **case)
    with pytest.raises(error, match=match) as exc:
        object_info("bad")
    assert "\n" not in str(exc.value)


def test_folders_that_cannot_be_objects(dropin):
    (dropin / "empty").mkdir(parents=True)
    with pytest.raises(AssetError, match=r"'empty' .* needs exactly one of mesh\.stl or mesh\.obj; found none"):
        object_info("empty")
    add_mesh(dropin, "025_mug")
    add_mesh(dropin, "box")
    with pytest.warns(UserWarning) as caught:
        names = object_names()
    assert "box" not in names and names.count("025_mug") == 1
    assert sorted(str(w.message).split("'")[1] for w in caught) == ["025_mug", "box"]
