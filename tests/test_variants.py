"""Per-world object variants: several YCB objects in one MuJoCo Warp model, one per world."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
import torch

from crossdex.errors import ConfigError
from crossdex.hands import load_hand
from crossdex.scene.builder import build_scene_spec
from crossdex.scene.config import load_scene_cfg
from crossdex.scene.variants import VARIANT_FIELDS, allocate_worlds, build_variant_scene
from crossdex.sim import WarpSim

OBJECTS = ("025_mug", "054_softball")  # 16 convex pieces and 1: spare slots are exercised
NWORLD = 4
PUSH_STEPS = 120  # 0.5 s at dt 1/240
PUSH_SPEED = 0.3  # m/s along x


@pytest.fixture(scope="module")
def scene():
    return build_variant_scene(load_hand("allegro"), OBJECTS, load_scene_cfg())


def test_allocate_worlds_largest_remainder():
    np.testing.assert_array_equal(allocate_worlds(10, 3), [0, 0, 0, 0, 1, 1, 1, 2, 2, 2])
    np.testing.assert_array_equal(allocate_worlds(7, 2, [1, 3]), [0, 0, 1, 1, 1, 1, 1])
    assert np.bincount(allocate_worlds(8192, 45)).min() == 8192 // 45
    with pytest.raises(ConfigError, match="weights"):
        allocate_worlds(4, 2, [1, -1])


def test_variant_tables_match_single_object_scenes(scene):
    """Each variant's geometry and inertia equal those of the scene built with that object alone."""
    for v, name in enumerate(OBJECTS):
        m = scene.variant_model(v)
        ref, _ = build_scene_spec("allegro", name, load_scene_cfg())
        ref = ref.compile()
        pieces = [g for g in range(ref.ngeom) if ref.geom(g).name.startswith("object_col_")]
        for g in pieces:
            mine = m.geom(ref.geom(g).name).id
            np.testing.assert_allclose(m.geom_aabb[mine], ref.geom_aabb[g], atol=1e-9)
            np.testing.assert_allclose(m.geom_pos[mine], ref.geom_pos[g], atol=1e-9)
            np.testing.assert_allclose(m.geom_quat[mine], ref.geom_quat[g], atol=1e-9)
        b = ref.body("object").id
        for f in ("body_mass", "body_inertia", "body_ipos", "dof_invweight0"):
            np.testing.assert_allclose(getattr(m, f), getattr(ref, f), atol=1e-9, err_msg=f"{name} {f}")
        present = scene.tables["geom_dataid"][v, list(scene.collision_slots)] >= 0
        assert present.sum() == len(pieces) and present[: len(pieces)].all()
        assert m.body_mass[b] == pytest.approx(0.1)


def test_box_cannot_be_mixed():
    with pytest.raises(ConfigError, match="box"):
        build_variant_scene(load_hand("allegro"), ("box", "025_mug"), load_scene_cfg())


def test_warp_worlds_simulate_their_own_object(scene):
    """One Warp model, worlds 0-1 the mug and 2-3 the softball: each world matches C MuJoCo on its variant."""
    cfg = load_scene_cfg()
    w2v = allocate_worlds(NWORLD, len(OBJECTS))
    sim = WarpSim(scene.mjm, NWORLD, substeps=1, nconmax=cfg.nconmax, njmax=cfg.njmax, device="cpu",
                  batch_sizes={f: NWORLD for f in VARIANT_FIELDS})
    sim.write_model_fields(scene.world_fields(w2v))
    dataid = sim.view(sim.model.geom_dataid).numpy()
    np.testing.assert_array_equal(dataid, scene.tables["geom_dataid"][w2v])
    for w in range(NWORLD):  # the C MuJoCo model of one world is that world's variant (contact reports use it)
        one, variant = sim.world_model(w), scene.variant_model(int(w2v[w]))
        scene.fill_spare_slots(one)
        for field in (*VARIANT_FIELDS, "geom_contype", "geom_conaffinity"):
            np.testing.assert_allclose(getattr(one, field), getattr(variant, field), rtol=1e-6, err_msg=field)

    # Push every object sideways at 0.3 m/s: the ball rolls on, the mug slides and stops.
    # Each world must behave as C MuJoCo does on that world's variant.
    m0 = scene.mjm
    body = m0.body("object").id
    dof = m0.jnt_dofadr[m0.body("object").jntadr[0]]
    qvel = sim.view(sim.data.qvel)
    qvel[:, dof] = PUSH_SPEED
    start = sim.view(sim.data.qpos)[0].numpy().copy()
    for _ in range(PUSH_STEPS):
        sim.step()
    sim.synchronize()
    com = sim.view(sim.data.xipos).numpy()[:, body]
    assert np.isfinite(com).all()

    ends = []
    for v in range(len(OBJECTS)):
        m = scene.variant_model(v)
        d = mujoco.MjData(m)
        d.qpos[:] = start
        d.qvel[dof] = PUSH_SPEED
        for _ in range(PUSH_STEPS):
            mujoco.mj_step(m, d)
        ends.append(d.xipos[body].copy())
        for w in np.flatnonzero(w2v == v):  # resting height of the centre of mass: each world its own object
            assert com[w, 2] == pytest.approx(ends[v][2], abs=2e-3), f"world {w} ({OBJECTS[v]})"
    mug, ball = np.flatnonzero(w2v == 0), np.flatnonzero(w2v == 1)
    # The mug slides to a stop where C MuJoCo stops it; the ball rolls on (in both simulators; a rolling
    # polyhedral hull is too sensitive to compare positions across two narrowphases).
    np.testing.assert_allclose(com[mug], np.broadcast_to(ends[0], com[mug].shape), atol=5e-3)
    assert ends[1][0] - ends[0][0] > 0.05 and (com[ball, 0] - com[mug, 0].max() > 0.03).all()
    # Contacts only ever involve object slots that exist in that world.
    nacon = int(sim.data.nacon.numpy()[0])
    geoms = sim.data.contact.geom.numpy()[:nacon]
    worlds = sim.data.contact.worldid.numpy()[:nacon]
    for (g1, g2), w in zip(geoms, worlds):
        for g in (g1, g2):
            if g in scene.collision_slots:
                assert dataid[w, g] >= 0, f"world {w} touches absent slot {g}"
