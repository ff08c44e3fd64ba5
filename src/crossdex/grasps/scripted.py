"""A scripted power grasp through the env's own action path: can a hand lift an object at all?

Two approaches. ``top`` (the default): the arm follows inverse-kinematics waypoints with the palm facing down over
the object's centre of mass (approach, grasp height, lift height, all raised alike for a tall object so that the
palm does not close inside it; the palm set back along the finger axis so the object sits under the fingers' base,
by the env's set-back plus the hand's own ``grasp_set_back``, cfg/hands/).
``side`` (tall objects, which a top-down close tips over): the palm faces the object from the arm's side with the
fingers horizontal, at the height of its centre of mass, reached along straight Cartesian paths (dense IK points)
over the object and down behind it, since a joint-space move from the rest pose sweeps the hand through it. The hand
goes from GRAB's first eigengrasp at its minimum (open) to its maximum (power grasp) through the hand's retarget
network. Each env of a hand tries one set-back. Used by the tests (a box) and by ``crossdex grasp-check`` (any
object, to check that a task is physically possible for a hand before training on it).
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from dataclasses import dataclass, replace
from typing import Any

import mujoco
import numpy as np
import torch

from crossdex.config import parse_overrides
from crossdex.envs.actions import unscale_from_limits
from crossdex.envs.grasp_env import GraspEnv
from crossdex.errors import ConfigError
from crossdex.grasps.contacts import object_contacts
from crossdex.hands import HandCfg, resolve_hands
from crossdex.human.eigengrasp import Eigengrasp
from crossdex.human.pinch import pinch_coordinates
from crossdex.objects.catalog import resolve_objects
from crossdex.scene.config import SceneCfg, load_scene_cfg
from crossdex.scene.ik import reach


APPROACHES = ("top", "side")
HAND_POSES = ("power", "pinch")


@dataclass(frozen=True)
class GraspScript:
    """Palm heights (raised alike for a tall object, ``below_top``), the phases between the waypoints they make, and
    the phase each capture stage ends (:mod:`crossdex.grasps.capture`)."""

    # top: approach, grasp and lift heights over the centre of mass; side: the approach over the object's top, the
    # grasp and the lift over the centre of mass (m)
    above_com: tuple[float, float, float] = (0.13, 0.05, 0.2)
    # how far the palm may sit below the object's top at grasp height (m, top); all three heights rise by what a
    # taller object needs (a mustard bottle's palm would otherwise close 6 cm inside it; the mug's sits 4 mm below
    # its rim)
    below_top: float = 0.005
    # (from waypoint, to waypoint, hand "open"/"closed", control steps); the arm moves over the first half, then
    # holds; waypoint -1 is the rest pose (the arm's targets then follow the path from it rather than jump)
    plan: tuple[tuple[int, int, str, int], ...] = ((0, 0, "open", 120), (0, 1, "open", 60), (1, 1, "closed", 60),
                                                   (1, 2, "closed", 120))
    approach: str = "top"
    # the plan phase at whose end (reach: a quarter into it) each capture stage is taken: reach, approach, pregrasp,
    # grasp (crossdex.envs.start_states.STAGE_NAMES)
    stage_phases: tuple[int, int, int, int] = (0, 0, 1, 2)
    # side: the palm's distance behind the object's face towards the arm at grasp (m), the way it comes in from
    # behind that (m), which horizontal way the fingers point (+1: left of the approach, -1: right) and the IK points
    # per straight segment of the path
    standoff: float = 0.02
    clearance: float = 0.08
    finger_side: int = -1
    path_points: int = 12
    # power: GRAB's first eigengrasp from its minimum (open) to its maximum (closed), the palm placed by
    # ``above_com``; pinch (top only, thin objects): the mean pose (open) to the thumb-index pinch
    # (crossdex.human.pinch), the heights of ``above_com`` and the set-back measured from the point between the
    # closed thumb's and index finger's tips instead of the palm
    hand_pose: str = "power"

    def __post_init__(self) -> None:
        if self.approach not in APPROACHES:
            raise ValueError(f"grasp approach {self.approach!r}: choose from {', '.join(APPROACHES)}")
        if self.hand_pose not in HAND_POSES:
            raise ValueError(f"grasp hand pose {self.hand_pose!r}: choose from {', '.join(HAND_POSES)}")
        if self.hand_pose == "pinch" and self.approach != "top":
            raise ValueError(f"a pinch grasp comes from the top, not approach {self.approach!r}: use approach 'top' "
                             "with hand pose 'pinch'")


    def hand_set_back(self, hand: HandCfg) -> float:
        """What ``hand``'s own ``grasp_set_back`` (cfg/hands/) adds to this script's set-backs (m): all of it for the
        top-down power grasp, nothing for a pinch (placed by its tips) or the side approach."""
        return hand.grasp_set_back if (self.approach, self.hand_pose) == ("top", "power") else 0.0


def approach_script(approach: str, hand_pose: str = "power") -> GraspScript:
    """The default script of an approach and hand pose (``--approach``, ``--hand-pose``); a pinch closes with the
    point between the tips at the object's centre of mass."""
    if hand_pose == "pinch":
        return GraspScript(above_com=(0.13, 0.0, 0.2), hand_pose="pinch", approach=approach)
    return side_script() if approach == "side" else GraspScript()


def side_script(lift: float = 0.42, **kw: Any) -> GraspScript:
    """The side approach: from the rest pose over the object (15 cm over its top) along a Cartesian path, down
    behind it, in to grasp height (its centre of mass), close, lift the palm by ``lift``."""
    plan = ((-1, 0, "open", 300), (0, 1, "open", 60), (1, 2, "open", 60), (2, 2, "closed", 60), (2, 3, "closed", 200))
    return GraspScript(above_com=(0.15, 0.0, lift), plan=plan, approach="side", stage_phases=(0, 1, 2, 3), **kw)


# over the centre of mass when the hand closes (m): the palm (power grasp), the point between the tips (pinch)
GRASP_HEIGHTS = {"power": 0.05, "pinch": 0.0}


def lift_script(env: GraspEnv, approach: str = "top", hand_pose: str = "power", grasp_height: float | None = None,
                lift_extra: float = 0.0, hold_steps: int = 200) -> GraspScript:
    """The script that lifts a held object's centre of mass to ``env``'s goal height (``make grasp-check``'s):
    top-down, the palm (power) or the pinch point closes ``grasp_height`` over the centre of mass (default
    :data:`GRASP_HEIGHTS`) and rises by the goal height; side, the palm closes at the centre of mass's height. The lift
    phase lasts ``hold_steps`` control steps (the arm rises over its first half); ``lift_extra`` raises it further
    (m), for a grasp in which the object slides down."""
    goal = env.cfg.reward.goal_height  # the COM's height above its rest height on the table, plus the table top
    if approach == "side":
        base = side_script(lift=goal - env.scene.table_top + lift_extra)
    else:
        height = GRASP_HEIGHTS[hand_pose] if grasp_height is None else grasp_height
        lift = height + goal - env.scene.table_top  # palm over the start COM: a held object's H reaches the goal
        base = GraspScript(above_com=(0.13, height, lift + lift_extra), hand_pose=hand_pose)
    return replace(base, plan=base.plan[:-1] + ((*base.plan[-1][:3], hold_steps),))


def grasp_inputs(obj: str, hands: str, scene_items: list[str], approach: str, hand_pose: str, copies: int
                 ) -> tuple[list[str], dict[str, Any], SceneCfg]:
    """The hands, scene overrides and scene of a scripted-grasp run (``crossdex grasp-check``, ``crossdex
    start-states``), checked: object, hands, scene keys (``--scene KEY=VALUE`` items), ``copies`` and a pinch from
    the top only; bad input raises :class:`CrossDexError` (or ValueError, for a pinch from the side)."""
    resolved = resolve_hands(hands)
    scene_overrides = parse_overrides(scene_items, "--scene")
    scene = load_scene_cfg(**scene_overrides)
    if obj != "box":
        resolve_objects([obj])
    approach_script(approach, hand_pose)  # GraspScript refuses a pinch from the side
    if copies < 1:
        raise ConfigError(f"--copies {copies} must be at least 1")
    return resolved, scene_overrides, scene


ArmPath = list[list[torch.Tensor]]  # per waypoint, the arm joint positions that lead to it (the last one: it)


def arm_waypoints(env: GraspEnv, group: int, set_back: float, script: GraspScript) -> ArmPath:
    """Arm joint positions of hand group ``group`` for each waypoint of ``script``: top-down, one per height of
    ``script.above_com``; side, a dense path to each (:func:`side_waypoints`)."""
    if script.approach == "side":
        return side_waypoints(env, group, set_back, script)
    g = env.groups[group]
    m, d = g.mjm, mujoco.MjData(g.mjm)
    mujoco.mj_forward(m, d)
    pinch = script.hand_pose == "pinch"
    over = d.xipos[g.obj_body].copy() if pinch else height_reference(m, d, g.obj_body, script)
    offset = pinch_offset(env, group) if pinch else np.zeros(3)  # palm frame: palm site -> the placed point
    set_back += script.hand_set_back(g.hand)  # a power grasp's palm sits back as far as its hand needs
    normal, down = np.asarray(g.hand.retarget.palm_normal), np.array([0.0, 0.0, -1.0])
    out = []
    for height in script.above_com:
        target = over + [0.0, 0.0, height]
        reach(m, d, g.info.palm_site, target, axis=normal, axis_target=down)
        rot = d.site_xmat[g.palm_site].reshape(3, 3)
        finger_axis = rot @ np.asarray(g.hand.retarget.finger_axis)
        reach(m, d, g.info.palm_site, target - rot @ offset - set_back * finger_axis, axis=normal, axis_target=down)
        out.append([torch.tensor(d.qpos[g.arm_qadr.numpy()], dtype=torch.float32)])
    return out


def pinch_offset(env: GraspEnv, group: int) -> np.ndarray:
    """The point between the thumb's and the index finger's tips of hand group ``group`` closed in its pinch
    (the joints its retarget network gives :func:`grasp_hand_actions`' ``closed``), in the palm site's frame (m),
    the arm at its model pose (the offset is in the palm's frame, so the arm's pose does not matter)."""
    g = env.groups[group]
    closed = grasp_hand_actions(env, "pinch")["closed"].to(env.device)
    q = env.hand_joint_targets(group, closed[None])[0]
    m, d = g.mjm, mujoco.MjData(g.mjm)
    d.qpos[g.hand_qadr.cpu().numpy()] = q.detach().cpu().numpy()
    mujoco.mj_forward(m, d)
    fingers = env.hands[group].fingers  # the thumb first; the index finger, else the next finger the hand has
    pair = [0, fingers.index("index") if "index" in fingers else 1]
    tips = d.site_xpos[g.all_tip_sites[pair].cpu().numpy()]
    return d.site_xmat[g.palm_site].reshape(3, 3).T @ (tips.mean(axis=0) - d.site_xpos[g.palm_site])


def side_waypoints(env: GraspEnv, group: int, set_back: float, script: GraspScript) -> ArmPath:
    """The side approach's path: palm normal horizontal from the arm's base towards the object, finger axis
    horizontal across it; waypoints over the object behind its face (``above_com[0]`` over its top), behind it at
    grasp height, at grasp (``standoff`` behind the face, ``set_back`` back along the fingers), lifted; each reached
    from the one before (the first from the rest pose) through ``path_points`` IK solutions along the straight line,
    the palm's orientation turned gradually."""
    g = env.groups[group]
    m, d = g.mjm, mujoco.MjData(g.mjm)
    d.qpos[g.arm_qadr.numpy()] = env.cfg.arm_rest_pose
    mujoco.mj_forward(m, d)
    com = d.xipos[g.obj_body].copy()
    towards = com - np.asarray(env.scene.arm_base_pos)
    towards = np.array([towards[0], towards[1], 0.0]) / np.linalg.norm(towards[:2])
    across = script.finger_side * np.cross([0.0, 0.0, 1.0], towards)
    behind = object_extent(m, d, g.obj_body, -towards) + com @ towards  # centre of mass to the face, along -towards
    grasp = com - (behind + script.standoff) * towards - set_back * across + [0.0, 0.0, script.above_com[1]]
    back = grasp - script.clearance * towards
    over = np.array([back[0], back[1], object_top(m, d, g.obj_body) + script.above_com[0]])
    keys = [over, back, grasp, grasp + [0.0, 0.0, script.above_com[2]]]
    normal, finger = np.asarray(g.hand.retarget.palm_normal), np.asarray(g.hand.retarget.finger_axis)
    rot = d.site_xmat[g.palm_site].reshape(3, 3)
    pose = (d.site_xpos[g.palm_site].copy(), rot @ normal, rot @ finger)
    out = []
    for key in keys:
        path = []
        for t in np.linspace(0.0, 1.0, script.path_points + 1)[1:]:
            reach(m, d, g.info.palm_site, (1 - t) * pose[0] + t * key, axis=normal,
                  axis_target=_towards(pose[1], towards, t), also=[(finger, _towards(pose[2], across, t))], iters=150)
            path.append(torch.tensor(d.qpos[g.arm_qadr.numpy()], dtype=torch.float32))
        out.append(path)
        pose = (key, towards, across)
    return out


def _towards(a: np.ndarray, b: np.ndarray, t: float) -> np.ndarray:
    """The unit direction a fraction ``t`` of the way from ``a`` to ``b`` (normalised linear interpolation)."""
    v = (1 - t) * np.asarray(a) + t * np.asarray(b)
    return v / np.linalg.norm(v)


def height_reference(m: mujoco.MjModel, d: mujoco.MjData, body: int, script: GraspScript) -> np.ndarray:
    """The point ``script.above_com`` is measured from: ``body``'s centre of mass, raised until the palm at grasp
    height sits at most ``script.below_top`` below the object's top."""
    over = d.xipos[body].copy()
    over[2] = max(over[2], object_top(m, d, body) - script.below_top - script.above_com[1])
    return over


def object_top(m: mujoco.MjModel, d: mujoco.MjData, body: int) -> float:
    """Height of the highest point of ``body``'s collision geoms (mesh vertices; a primitive's bounding box)."""
    return object_extent(m, d, body, np.array([0.0, 0.0, 1.0]))


def object_extent(m: mujoco.MjModel, d: mujoco.MjData, body: int, direction: np.ndarray) -> float:
    """The largest ``direction @ x`` over the points ``x`` of ``body``'s collision geoms (world frame; mesh vertices,
    a primitive's bounding box): how far the body reaches along a unit direction."""
    far = -np.inf
    for geom in np.flatnonzero((m.geom_bodyid == body) & ((m.geom_contype | m.geom_conaffinity) != 0)):
        local = d.geom_xmat[geom].reshape(3, 3).T @ direction  # the direction in the geom's frame
        if m.geom_type[geom] == mujoco.mjtGeom.mjGEOM_MESH:
            mesh = m.geom_dataid[geom]
            verts = m.mesh_vert[m.mesh_vertadr[mesh]: m.mesh_vertadr[mesh] + m.mesh_vertnum[mesh]]
            reach_local = float((verts @ local).max())
        else:
            centre, half = m.geom_aabb[geom, :3], m.geom_aabb[geom, 3:]
            reach_local = float(local @ centre + np.abs(local) @ half)
        far = max(far, float(direction @ d.geom_xpos[geom]) + reach_local)
    return far


def grasp_hand_actions(env: GraspEnv, hand_pose: str = "power") -> dict[str, torch.Tensor]:
    """Normalised eigengrasp actions of the open and the closed hand: ``power``, the first eigengrasp at its min /
    max; ``pinch``, the mean pose (all coordinates 0) / the thumb-index pinch (:func:`pinch_coordinates`)."""
    basis = env.eigen.basis.to("cpu")
    if hand_pose == "pinch":
        coords = {"open": torch.zeros(basis.k), "closed": _pinch(basis)}
    else:
        coords = {name: torch.zeros(basis.k).index_fill(0, torch.tensor([0]), float(value))
                  for name, value in (("open", basis.min_values[0]), ("closed", basis.max_values[0]))}
    return {name: unscale_from_limits(w, basis.min_values, basis.max_values).clamp(-1, 1)
            for name, w in coords.items()}


_PINCHES: dict[int, torch.Tensor] = {}


def _pinch(basis: Eigengrasp) -> torch.Tensor:
    """:func:`pinch_coordinates` of GRAB's basis with ``basis.k`` components, computed once per k."""
    if basis.k not in _PINCHES:
        _PINCHES[basis.k] = pinch_coordinates(basis)
    return _PINCHES[basis.k]


def object_com_height(env: GraspEnv) -> torch.Tensor:
    """Height of the object's centre of mass in every env (m, on the CPU)."""
    return torch.cat([g.xipos[:, g.obj_body, 2] for g in env.groups]).cpu()


def scripted_actions(env: GraspEnv, set_backs: tuple[float, ...], script: GraspScript = GraspScript()
                     ) -> Iterator[torch.Tensor]:
    """The actions of ``script``, one control step at a time, env ``j`` of every hand using ``set_backs[j]`` (the env
    needs ``len(set_backs)`` envs per hand). In a phase from waypoint ``src`` to ``dst`` the arm targets move along
    the path to each waypoint in turn over the first half of its steps (from ``src``: linearly; from the rest pose,
    ``src = -1``: along the first waypoint's path), then hold."""
    per_hand = env.num_envs // len(env.groups)
    if per_hand != len(set_backs):
        raise ValueError(f"{per_hand} envs per hand for {len(set_backs)} set-backs: give one env per set-back")
    hand_action = grasp_hand_actions(env, script.hand_pose)
    rest = torch.tensor(env.cfg.arm_rest_pose, dtype=torch.float32)
    paths = []
    for i in range(len(env.groups)):
        by_set_back = {s: arm_waypoints(env, i, s, script) for s in set(set_backs)}
        paths.append([by_set_back[s] for s in set_backs])
    for src, dst, hand, steps in script.plan:
        legs = [[torch.stack([rest if src < 0 else p[src][-1]] + [q for w in p[src + 1: dst + 1] for q in w])
                 for p in group] for group in paths]
        for t in range(steps):
            a = min(1.0, 2.0 * (t + 1) / steps)
            actions = torch.zeros(env.num_envs, env.num_actions)
            for i, g in enumerate(env.groups):
                for j, leg in enumerate(legs[i]):
                    actions[env.slices[i].start + j, :6] = unscale_from_limits(along(leg, a), g.arm_lo, g.arm_hi)
                actions[env.slices[i], 6:] = hand_action[hand]
            actions[:, :6] = env.arm_actions_for(actions[:, :6].to(env.device)).cpu()
            yield actions


def along(points: torch.Tensor, a: float) -> torch.Tensor:
    """The point a fraction ``a`` of the way along the polyline ``points`` (``(n, d)``, equal shares per segment)."""
    if len(points) == 1:
        return points[0]
    x = a * (len(points) - 1)
    k = min(int(x), len(points) - 2)
    return points[k] + (x - k) * (points[k + 1] - points[k])


def run_scripted_grasp(env: GraspEnv, set_backs: tuple[float, ...], script: GraspScript = GraspScript(),
                       action_noise: float | torch.Tensor = 0.0, seed: int = 0, contacts_at: tuple[int, ...] = (),
                       after_step: Callable[[int], None] | None = None) -> dict[str, dict[str, Any]]:
    """Run ``script`` with env ``j`` of every hand using ``set_backs[j]`` (the env needs ``len(set_backs)`` envs per
    hand and episodes longer than the script; set-backs may repeat). ``action_noise``: Gaussian noise of this std
    (one number, or one per action dimension) added to the normalised actions (as a PPO policy's exploration adds it
    to its mean), then clipped to [-1, 1].
    Returns per hand, one entry per env: the object's final and highest centre-of-mass height (m; the highest before
    the episode ended), the control step at which the episode ended (-1: it did not) and whether it ended in
    success; with ``contacts_at`` (control steps), ``contacts``: per step, per env, what holds the object after that
    step (:func:`crossdex.grasps.contacts.object_contacts`; ``null`` for an env whose episode had ended).
    ``after_step(step)`` is called after every control step (e.g. to draw the worlds)."""
    gen = torch.Generator().manual_seed(seed)
    highest = torch.full((env.num_envs,), -np.inf)
    ended = torch.full((env.num_envs,), -1, dtype=torch.long)
    succeeded = torch.zeros(env.num_envs, dtype=torch.bool)
    com = object_com_height(env)
    contacts: dict[int, dict[str, list[dict | None]]] = {}
    for step, actions in enumerate(scripted_actions(env, set_backs, script)):
        actions = (actions + torch.as_tensor(action_noise) * torch.randn(actions.shape, generator=gen)).clamp(-1, 1)
        com_before = com
        _, _, done, extras = env.step(actions)
        com = object_com_height(env)
        first_end = (ended < 0) & done.cpu()
        succeeded |= first_end & extras["success"].cpu()
        highest = torch.where(ended < 0, torch.maximum(highest, torch.where(first_end, com_before, com)), highest)
        ended = torch.where(first_end, torch.full_like(ended, step), ended)
        if after_step is not None:
            after_step(step)
        if step in contacts_at:
            for i, g in enumerate(env.groups):
                contacts.setdefault(i, {})[str(step)] = [
                    object_contacts(g, w) if ended[env.slices[i].start + w] < 0 else None for w in range(g.num_envs)]
    out = {}
    for i, h in enumerate(env.hands):
        s = env.slices[i]
        out[h.name] = {"final_com_z": [round(float(z), 4) for z in com[s]],
                       "highest_com_z": [round(float(z), 4) for z in highest[s]],
                       "ended_at_step": [int(e) for e in ended[s]], "succeeded": [bool(v) for v in succeeded[s]]}
        if contacts_at:
            out[h.name]["contacts"] = contacts.get(i, {})
    return out
