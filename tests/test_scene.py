"""Every registered hand on the RM65 arm: compile, counts, kinematics, couplings, contacts, errors."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
import torch
from conftest import compiled_scene

from crossdex.errors import AssetError, ConfigError, UnknownNameError
from crossdex.hands import hand_names, load_hand
from crossdex.kinematics import HandKinematics
from crossdex.scene.builder import ARM_JOINTS, build_scene_spec
from crossdex.scene.config import load_scene_cfg
from crossdex.scene.urdf import urdf_spec
from crossdex.sim import WarpSim

PAPER_DOF = {"shadow": 22, "allegro": 16, "svh": 20, "ability": 10, "leap": 16, "inspire": 12}  # the paper's hands


def _set_joints(m: mujoco.MjModel, d: mujoco.MjData, names, values) -> None:
    for name, value in zip(names, values):
        d.qpos[m.jnt_qposadr[m.joint(name).id]] = value


def test_counts_match_registry_and_paper(hand):
    m, info = compiled_scene(hand, "box")
    cfg = load_hand(hand)
    assert cfg.num_dof == PAPER_DOF.get(hand, cfg.num_dof)  # other hands: only their YAML says
    hinges = [j for j in range(m.njnt) if m.jnt_type[j] == mujoco.mjtJoint.mjJNT_HINGE]
    assert len(hinges) == len(ARM_JOINTS) + cfg.num_dof
    assert m.nu == len(ARM_JOINTS) + cfg.num_actuated
    assert m.neq == len(cfg.coupled_joints)
    assert info.actuators == ARM_JOINTS + cfg.actuated_joints
    assert len(info.tip_sites) == len(cfg.fingertip_links)


@pytest.mark.parametrize("gravcomp", [False, True])
def test_robot_gravity_compensation_removes_the_arm_sag(gravcomp):
    """Driven to the zero pose for 1 s, the stretched-out arm sags under gravity by several mm (kp 1000); with
    gravity compensation the palm stays where the kinematics put it, in C MuJoCo and in MuJoCo Warp."""
    m, info = compiled_scene("allegro", None, robot_gravity_compensation=gravcomp)
    assert (m.ngravcomp > 0) == gravcomp
    d = mujoco.MjData(m)
    mujoco.mj_kinematics(m, d)
    palm = m.site(info.palm_site).id
    nominal = d.site_xpos[palm].copy()
    d.ctrl[:] = np.clip(0.0, m.actuator_ctrlrange[:, 0], m.actuator_ctrlrange[:, 1])
    steps = int(1.0 / m.opt.timestep)
    for _ in range(steps):
        mujoco.mj_step(m, d)
    sag = nominal[2] - d.site_xpos[palm][2]
    assert (sag < 1e-3) if gravcomp else (sag > 3e-3)
    if not gravcomp:
        return
    sim = WarpSim(m, 2, substeps=1, nconmax=8, njmax=64, device="cpu")
    sim.view(sim.data.ctrl)[:] = torch.as_tensor(d.ctrl, dtype=torch.float32)
    for _ in range(steps):
        sim.step()
    sim.synchronize()
    np.testing.assert_allclose(sim.view(sim.data.site_xpos)[:, palm].numpy(), np.stack([d.site_xpos[palm]] * 2),
                               atol=5e-4)


def test_couplings_can_be_switched_off():
    m, _ = compiled_scene("svh", None, enforce_couplings=False)
    assert m.neq == 0 and m.nu == 6 + 20


def test_sites_match_pytorch_kinematics(hand):
    """Palm and fingertip sites from MuJoCo equal pytorch-kinematics FK of the same URDF within 1 mm."""
    m, info = compiled_scene(hand)
    d = mujoco.MjData(m)
    kin = HandKinematics(hand, dtype=torch.float64)
    lo, hi = np.array([m.joint(j).range for j in kin.joint_names]).T
    q = np.random.default_rng(0).uniform(lo, hi, size=(20, len(lo)))
    palm, tips = kin.keypoints(torch.from_numpy(q[:, 6:]), torch.from_numpy(q[:, :6]))
    expected = torch.cat([palm[:, None], tips], dim=1).numpy()
    base = int(m.body("arm_link1").parentid[0])
    for i in range(len(q)):
        _set_joints(m, d, kin.joint_names, q[i])
        mujoco.mj_kinematics(m, d)
        rot, origin = d.xmat[base].reshape(3, 3), d.xpos[base]
        got = np.stack([rot.T @ (d.site(s).xpos - origin) for s in (info.palm_site, *info.tip_sites)])
        np.testing.assert_allclose(got, expected[i], atol=1e-3)


@pytest.mark.parametrize("hand_name", ["svh", "ability", "inspire"])
def test_coupled_joints_track_driver(hand_name):
    m, _ = compiled_scene(hand_name)
    d = mujoco.MjData(m)
    cfg = load_hand(hand_name)
    rng = np.random.default_rng(1)
    for k in range(m.nu):
        lo, hi = m.actuator_ctrlrange[k]
        d.ctrl[k] = rng.uniform(lo, hi) if k >= 6 else 0.0
    for _ in range(round(1.0 / m.opt.timestep)):
        mujoco.mj_step(m, d)
    for c in cfg.coupled_joints:
        q_joint = d.qpos[m.jnt_qposadr[m.joint(c.joint).id]]
        q_driver = d.qpos[m.jnt_qposadr[m.joint(c.driver).id]]
        lo, hi = m.joint(c.joint).range
        target = np.clip(c.multiplier * q_driver + c.offset, lo, hi)
        assert abs(q_joint - target) < 0.02, (c.joint, q_joint, target)


def test_box_rests_on_table():
    m, info = compiled_scene("allegro", "box")
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    z0 = d.body(info.object_body).xpos[2]
    for _ in range(round(2.0 / m.opt.timestep)):
        mujoco.mj_step(m, d)
    assert abs(d.body(info.object_body).xpos[2] - z0) < 0.005


def test_fingers_closing_on_box_do_not_penetrate(hand):
    """Float a box in front of the open palm, where the closing fingers meet; penetration stays < 5 mm."""
    m, info = compiled_scene(hand, "box")
    d = mujoco.MjData(m)
    m.opt.gravity[:] = 0
    lower, upper = m.actuator_ctrlrange[6:].T
    closed = 0.6 * upper + 0.4 * lower
    obj = m.jnt_qposadr[m.body(info.object_body).jntadr[0]]
    d.qpos[obj:obj + 3] = [0, 2.0, 0.5]  # park the box away, close the hand in free air
    d.ctrl[6:] = closed
    for _ in range(round(0.5 / m.opt.timestep)):
        mujoco.mj_step(m, d)
    tips = np.mean([d.site(s).xpos for s in info.tip_sites], axis=0)
    direction = tips - d.site(info.palm_site).xpos
    direction /= np.linalg.norm(direction)
    mujoco.mj_resetData(m, d)
    mujoco.mj_forward(m, d)
    palm = d.site(info.palm_site).xpos.copy()
    for offset in np.arange(0.0, 0.2, 0.005):  # the first spot along that line clear of the open hand
        d.qpos[obj:obj + 3] = palm + offset * direction
        mujoco.mj_forward(m, d)
        if d.ncon == 0:
            break
    assert d.ncon == 0
    d.ctrl[6:] = closed
    deepest, touched = 0.0, False
    for _ in range(round(1.0 / m.opt.timestep)):
        mujoco.mj_step(m, d)
        if d.ncon:
            touched = True
            deepest = max(deepest, -d.contact.dist[: d.ncon].min())
    assert touched, f"{hand}: the closing fingers never touched the box"
    assert deepest < 0.005, f"{hand}: penetration {deepest * 1000:.1f} mm"


def test_primitive_hand_collision_fits_each_mesh_with_a_box_or_capsule(hand):
    """hand_collision=primitive: no hand mesh collides any more; each mesh geom became a capsule (finger links) or a
    box (rigid palm parts) on the same body, centred where the mesh was and of about its size (fitted by inertia, so
    within 0.4-1.35 of the mesh's longest half extent)."""
    mesh, _ = compiled_scene(hand, "box")
    prim, _ = compiled_scene(hand, "box", hand_collision="primitive")
    assert mesh.ngeom == prim.ngeom
    capsule, box, mesh_type = (int(t) for t in (mujoco.mjtGeom.mjGEOM_CAPSULE, mujoco.mjtGeom.mjGEOM_BOX,
                                                 mujoco.mjtGeom.mjGEOM_MESH))
    fitted = [g for g in range(mesh.ngeom) if mesh.geom_type[g] == mesh_type and mesh.geom_contype[g]]
    assert fitted, f"{hand} has no collision meshes to fit"
    assert not any(prim.geom_type[g] == mesh_type and prim.geom_contype[g] for g in range(prim.ngeom))
    for g in fitted:
        assert prim.geom_type[g] in (capsule, box)
        assert prim.geom_bodyid[g] == mesh.geom_bodyid[g]
        np.testing.assert_allclose(prim.geom_pos[g], mesh.geom_pos[g], atol=1e-6)
        half = mesh.geom_aabb[g][3:].max()  # the mesh's longest half extent (its principal frame)
        size = prim.geom_size[g]
        reach = size[0] + size[1] if prim.geom_type[g] == capsule else size.max()
        assert (size[:2 if prim.geom_type[g] == capsule else 3] > 0).all()
        assert 0.4 * half <= reach <= 1.35 * half, f"{hand} geom {g}: fitted reach {reach:.4f}, mesh {half:.4f}"


def test_unknown_hand_collision_is_rejected():
    with pytest.raises(ConfigError, match="hand_collision 'hull' is not one of mesh, primitive"):
        load_scene_cfg(hand_collision="hull")


def test_unknown_hand_lists_valid_names():
    with pytest.raises(UnknownNameError, match=f"unknown hand 'barrett'; valid: {', '.join(hand_names())}$"):
        build_scene_spec("barrett")


def test_unknown_scene_key_is_rejected():
    with pytest.raises(ConfigError, match="unknown key 'timestepp'"):
        load_scene_cfg(timestepp=0.01)


def test_command_line_overrides_are_read_as_yaml_and_checked():
    from crossdex.config import parse_overrides

    over = parse_overrides(["substeps=2", "contact_solref=[0.02, 1.0]", "cone=elliptic"], "--scene")
    assert over == {"substeps": 2, "contact_solref": [0.02, 1.0], "cone": "elliptic"}
    assert load_scene_cfg(**over).timestep == pytest.approx(1 / 120)
    with pytest.raises(ConfigError, match="--scene 'substeps': expected KEY=VALUE"):
        parse_overrides(["substeps"], "--scene")
    with pytest.raises(ConfigError, match="unknown key 'substep'"):
        load_scene_cfg(**parse_overrides(["substep=2"], "--scene"))


def test_missing_asset_root_names_the_variable(monkeypatch, tmp_path):
    from crossdex.paths import asset_root

    monkeypatch.setenv("CROSSDEX_ASSETS", str(tmp_path / "nowhere"))
    with pytest.raises(AssetError, match="CROSSDEX_ASSETS.*docs/assets.md.*dex-urdf.*ros2_rm_robot.*YCB"):
        asset_root()


def test_urdf_with_missing_mesh_names_the_file(tmp_path):
    urdf = tmp_path / "broken.urdf"
    urdf.write_text('<robot name="b"><link name="a"><visual><geometry><mesh filename="gone.stl"/></geometry>'
                    "</visual></link></robot>")
    with pytest.raises(AssetError, match="gone.stl"):
        urdf_spec(urdf)


def test_malformed_urdf_names_the_file(tmp_path):
    urdf = tmp_path / "bad.urdf"
    urdf.write_text("<robot name='x'><link></robot>")
    with pytest.raises(AssetError, match="malformed URDF .*bad.urdf"):
        urdf_spec(urdf)
