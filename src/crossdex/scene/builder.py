"""Assemble RM65 arm + hand + table + object into one MuJoCo scene (``MjSpec``).

Collision roles (``contype`` / ``conaffinity`` bits): hand-object, object-table and hand-table
collide; arm links and hand self-collision do not (both switchable in ``cfg/scene.yaml``).
Visual meshes sit in geom group 2 and never collide; collision geoms sit in group 3.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from crossdex.hands import HandCfg, load_hand
from crossdex.hands.check import warn_hand
from crossdex.scene.config import SceneCfg, load_scene_cfg
from crossdex.scene.geoms import (BIT_HAND, BIT_OBJECT, BIT_TABLE, GROUP_COLLISION, GROUP_VISUAL, OBJECT_BODY,
                                  set_contact_params)
from crossdex.scene.objects import add_scene_object
from crossdex.scene.urdf import urdf_spec

ARM_JOINTS = tuple(f"arm_joint{i}" for i in range(1, 7))
PALM_SITE = "palm"
TABLE_GEOM = "table"


def tip_site(finger: str) -> str:
    return f"tip_{finger}"


@dataclass(frozen=True)
class SceneInfo:
    """Names a compiled scene is addressed by (joint, actuator and site order are fixed here)."""

    hand: str
    arm_joints: tuple[str, ...]
    hand_joints: tuple[str, ...]  # actuated first, then coupled
    actuators: tuple[str, ...]  # arm joints, then driven hand joints
    palm_site: str
    tip_sites: tuple[str, ...]  # one per fingertip link, named by the human finger it follows (thumb first)
    mount_body: str  # hand root body; its pos is the arm->hand mount offset
    object_body: str | None


def _subtree_bodies(body: mujoco.MjsBody) -> list[mujoco.MjsBody]:
    out, stack = [], [body]
    while stack:
        b = stack.pop()
        out.append(b)
        stack.extend(b.bodies)
    return out


def _is_visual(geom: mujoco.MjsGeom) -> bool:
    return geom.contype == 0 and geom.conaffinity == 0


def _fitted_primitive(body: mujoco.MjsBody, hand: HandCfg) -> mujoco.mjtGeom:
    """The primitive MuJoCo fits to a hand link's collision mesh (the geom keeps its ``meshname``, so the compiler
    sizes and places it by the mesh's inertia): a capsule for finger links (jointed, or a fingertip), a box for
    rigid palm parts."""
    finger = len(body.joints) > 0 or body.name in hand.fingertip_links
    return mujoco.mjtGeom.mjGEOM_CAPSULE if finger else mujoco.mjtGeom.mjGEOM_BOX


def _setup_geoms(spec: mujoco.MjSpec, hand: HandCfg, cfg: SceneCfg) -> None:
    hand_bodies = {b.name for b in _subtree_bodies(spec.body(hand.hand_root_link))}
    hand_affinity = BIT_OBJECT | (BIT_TABLE if cfg.hand_table_collision else 0)
    hand_affinity |= BIT_HAND if cfg.hand_self_collision else 0
    collision_meshes = set()
    for geom in list(spec.geoms):
        if _is_visual(geom):
            geom.group = GROUP_VISUAL
            continue
        if geom.parent.name in hand_bodies:
            geom.contype, geom.conaffinity = BIT_HAND, hand_affinity
            geom.group = GROUP_COLLISION
            set_contact_params(geom, cfg)
            if geom.type == mujoco.mjtGeom.mjGEOM_MESH and cfg.hand_collision == "primitive":
                geom.type = _fitted_primitive(geom.parent, hand)
            if geom.type == mujoco.mjtGeom.mjGEOM_MESH:
                collision_meshes.add(geom.meshname)
        elif cfg.arm_collision:
            geom.contype, geom.conaffinity, geom.group = BIT_HAND, BIT_OBJECT | BIT_TABLE, GROUP_COLLISION
        else:
            spec.delete(geom)
    for mesh in spec.meshes:
        if mesh.name in collision_meshes:
            mesh.maxhullvert = cfg.maxhullvert


def _add_drive(spec: mujoco.MjSpec, joint: str, kp: float, force: float) -> None:
    jnt = spec.joint(joint)
    act = spec.add_actuator(name=joint, target=joint, trntype=mujoco.mjtTrn.mjTRN_JOINT)
    act.set_to_position(kp=kp)
    act.ctrllimited, act.ctrlrange = True, jnt.range
    act.forcelimited, act.forcerange = True, np.array([-force, force])


def _setup_joints(spec: mujoco.MjSpec, hand: HandCfg, cfg: SceneCfg) -> tuple[str, ...]:
    """Damping, armature, position drives and couplings; returns the actuator names in order."""
    for name in ARM_JOINTS:
        jnt = spec.joint(name)
        jnt.damping, jnt.armature = [cfg.arm_damping, 0, 0], cfg.arm_armature
        _add_drive(spec, name, cfg.arm_kp, cfg.arm_force_limit)
    for name in hand.joints:
        jnt = spec.joint(name)
        jnt.damping, jnt.armature = [cfg.hand_damping, 0, 0], cfg.hand_armature
    driven = hand.actuated_joints if cfg.enforce_couplings else hand.joints
    for name in driven:
        _add_drive(spec, name, cfg.hand_kp, cfg.hand_force_limit)
    if cfg.enforce_couplings:
        for c in hand.coupled_joints:
            eq = spec.add_equality(type=mujoco.mjtEq.mjEQ_JOINT, name1=c.joint, name2=c.driver)
            eq.name = f"couple_{c.joint}"
            eq.data = np.array([c.offset, c.multiplier] + [0.0] * 10)
            eq.solref = np.array([2 * cfg.timestep * 2, 1.0])
    return ARM_JOINTS + tuple(driven)


def _add_sites(spec: mujoco.MjSpec, hand: HandCfg) -> tuple[str, ...]:
    spec.body(hand.palm_link).add_site(name=PALM_SITE, pos=hand.palm_offset, size=[0.008] * 3, group=4)
    names = []
    for finger, link in zip(hand.fingers, hand.fingertip_links):
        spec.body(link).add_site(name=tip_site(finger), size=[0.006] * 3, group=4)
        names.append(tip_site(finger))
    return tuple(names)


def _look_at(pos: np.ndarray, target: np.ndarray) -> np.ndarray:
    """Camera ``xyaxes`` looking from ``pos`` at ``target`` with world z up."""
    forward = (target - pos) / np.linalg.norm(target - pos)
    x = np.cross(forward, [0.0, 0.0, 1.0])
    x /= np.linalg.norm(x)
    return np.concatenate([x, np.cross(x, forward)])


def _add_world(spec: mujoco.MjSpec, cfg: SceneCfg) -> None:
    world = spec.worldbody
    sx, sy, sz = cfg.table_size
    world.add_geom(name=TABLE_GEOM, type=mujoco.mjtGeom.mjGEOM_BOX, size=[sx / 2, sy / 2, sz / 2],
                   pos=[0, 0, sz / 2], contype=BIT_TABLE, conaffinity=BIT_HAND | BIT_OBJECT,
                   rgba=[0.55, 0.42, 0.3, 1], group=GROUP_VISUAL)
    set_contact_params(spec.geom(TABLE_GEOM), cfg)
    world.add_geom(name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[3, 3, 0.1],
                   contype=BIT_TABLE, conaffinity=BIT_OBJECT, rgba=[0.82, 0.84, 0.86, 1], group=GROUP_VISUAL)
    # The vertical panel the arm is bolted to (visual only, as in CrossDex's scene).
    px = cfg.arm_base_pos[0] - 0.03
    world.add_geom(name="panel", type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.03, 0.75, 0.55], pos=[px, 0, 0.55],
                   contype=0, conaffinity=0, rgba=[0.3, 0.3, 0.32, 1], group=GROUP_VISUAL)
    world.add_light(name="key", pos=[0.5, -0.6, 2.0], dir=[-0.3, 0.3, -1.0], diffuse=[0.8, 0.8, 0.8])
    world.add_light(name="fill", pos=[-0.5, 0.8, 2.0], dir=[0.3, -0.4, -1.0], diffuse=[0.4, 0.4, 0.4],
                    castshadow=False)
    obj = np.asarray(cfg.object_pos)
    for name, pos, target in (("overview", [1.0, -1.1, 1.2], [-0.1, 0, 0.5]),
                              ("closeup", obj + [0.4, -0.4, 0.4], obj + [0.0, 0, 0.15])):
        world.add_camera(name=name, pos=pos, xyaxes=_look_at(np.asarray(pos), np.asarray(target)))


def _set_options(spec: mujoco.MjSpec, cfg: SceneCfg) -> None:
    opt = spec.option
    opt.timestep = cfg.timestep
    opt.integrator = getattr(mujoco.mjtIntegrator, f"mjINT_{cfg.integrator.upper()}")
    opt.cone = getattr(mujoco.mjtCone, f"mjCONE_{cfg.cone.upper()}")
    opt.iterations, opt.ls_iterations = cfg.solver_iterations, cfg.ls_iterations
    spec.visual.global_.offwidth, spec.visual.global_.offheight = 1280, 960


def build_scene_spec(hand: str | HandCfg, obj: str | None = None, cfg: SceneCfg | None = None
                     ) -> tuple[mujoco.MjSpec, SceneInfo]:
    """The full scene of ``hand`` on the arm, with object ``obj`` (a YCB name, ``"box"``, or None)."""
    hand = load_hand(hand) if isinstance(hand, str) else hand
    cfg = load_scene_cfg() if cfg is None else cfg
    warn_hand(hand)  # implausible URDF values, once per hand (crossdex.hands.check)
    spec = urdf_spec(hand.urdf_path)
    spec.modelname = f"rm65_{hand.name}"
    base = spec.worldbody.first_body()
    base.pos, base.quat = cfg.arm_base_pos, cfg.arm_base_quat
    if cfg.robot_gravity_compensation:  # the official code's disable_gravity for the robot asset
        for body in _subtree_bodies(base):
            body.gravcomp = 1.0
    _setup_geoms(spec, hand, cfg)
    actuators = _setup_joints(spec, hand, cfg)
    tips = _add_sites(spec, hand)
    _add_world(spec, cfg)
    _set_options(spec, cfg)
    object_body = None
    if obj is not None:
        add_scene_object(spec, obj, cfg)
        object_body = OBJECT_BODY
    info = SceneInfo(hand=hand.name, arm_joints=ARM_JOINTS, hand_joints=hand.joints, actuators=actuators,
                     palm_site=PALM_SITE, tip_sites=tips, mount_body=hand.hand_root_link, object_body=object_body)
    return spec, info
