"""What holds the object in one world: its contacts, their forces, and how hard the hand's drives push.

A diagnostic for a grasp that slips. The world's state (positions, velocities, controls) and its batched model
fields (mount offset, friction, masses, object variants: ``WarpSim.world_model``) are copied from the MuJoCo Warp batch into a MuJoCo ``MjData``, and
``mj_forward`` recomputes the contacts and their forces there; for a settled grasp these match the batch's own to
the solver's tolerance. Per body touching the object: how many contacts, the summed normal force and the summed
tangential (friction) force; besides: the object's weight, the friction the contacts could give (``mu`` times the
normal force; a grasp holds only if it exceeds what is needed, which is at least the weight, which the tangential
forces carry when the object hangs in a vertical-palm grasp), and per hand drive its force against its limit.
"""

from __future__ import annotations

import mujoco
import numpy as np

from crossdex.envs.hand_group import HandGroup

SATURATED = 0.99  # a drive at this share of its force limit or more counts as saturated


def world_mjdata(group: HandGroup, world: int) -> tuple[mujoco.MjModel, mujoco.MjData]:
    """A copy of ``group``'s model with world ``world``'s batched fields, and its state, after ``mj_forward``."""
    m = group.sim.world_model(world)
    if group.variants is not None:
        group.variants.fill_spare_slots(m)
    d = mujoco.MjData(m)
    d.qpos[:] = group.qpos[world].detach().cpu().numpy()
    d.qvel[:] = group.qvel[world].detach().cpu().numpy()
    d.ctrl[:] = group.ctrl[world].detach().cpu().numpy()
    d.qacc_warmstart[:] = group.qacc_warmstart[world].detach().cpu().numpy()
    mujoco.mj_forward(m, d)
    return m, d


def object_contacts(group: HandGroup, world: int) -> dict:
    """The contacts on the object of world ``world`` of ``group``, summed per touching body (``bodies``: name ->
    contacts, normal force, tangential force, in N), their net force on the object (world frame, N; a resting or
    held object's balances its weight), and the quantities that say whether they can hold it: the
    object's weight (N), the friction available (sum of ``mu * normal`` over the hand's contacts, N), the hand's
    summed tangential force (N), the object's centre-of-mass height and its frame's speed (m/s), and the hand drives' force use
    (share of the limit per drive; how many are saturated)."""
    m, d = world_mjdata(group, world)
    obj = group.obj_body
    force = np.zeros(6)
    bodies: dict[str, dict[str, float]] = {}
    hand_names: set[str] = set()
    available, net = 0.0, np.zeros(3)
    for i in range(d.ncon):
        c = d.contact[i]
        b1, b2 = int(m.geom_bodyid[c.geom1]), int(m.geom_bodyid[c.geom2])
        if obj not in (b1, b2):
            continue
        other = b2 if b1 == obj else b1
        mujoco.mj_contactForce(m, d, i, force)
        normal, tangential = float(force[0]), float(np.hypot(force[1], force[2]))
        # the contact frame's rows are its normal (from geom1 to geom2) and tangents; the force acts on geom2
        net += (1.0 if b2 == obj else -1.0) * (c.frame.reshape(3, 3).T @ force[:3])
        name = m.body(other).name or f"body{other}"
        entry = bodies.setdefault(name, {"contacts": 0, "normal_n": 0.0, "tangential_n": 0.0})
        entry["contacts"] += 1
        entry["normal_n"] += normal
        entry["tangential_n"] += tangential
        if _is_hand_body(group, other):
            hand_names.add(name)
            available += float(c.friction[0]) * normal
    act = np.array([m.actuator(a).id for a in group.info.actuators[len(group.info.arm_joints):]])
    use = np.abs(d.actuator_force[act]) / np.maximum(m.actuator_forcerange[act, 1], 1e-9)
    mass = float(m.body_subtreemass[obj])
    return {
        "bodies": {n: {k: round(v, 4) for k, v in e.items()} for n, e in sorted(bodies.items())},
        "hand_bodies_touching": len(hand_names),
        "hand_normal_n": round(sum(bodies[n]["normal_n"] for n in hand_names), 4),
        "hand_tangential_n": round(sum(bodies[n]["tangential_n"] for n in hand_names), 4),
        "friction_available_n": round(available, 4),
        "net_force_n": [round(float(f), 4) for f in net],
        "weight_n": round(mass * float(-m.opt.gravity[2]), 4),
        "com_z": round(float(d.xipos[obj, 2]), 4),
        "speed": round(float(np.linalg.norm(d.qvel[group.obj_dadr: group.obj_dadr + 3])), 4),
        "drive_force_use": [round(float(u), 3) for u in use],
        "drives_saturated": int((use >= SATURATED).sum()),
    }


def _is_hand_body(group: HandGroup, body: int) -> bool:
    """Whether ``body`` belongs to the hand (the mount body's subtree)."""
    m = group.mjm
    while body > 0:
        if body == group.mount_body:
            return True
        body = int(m.body_parentid[body])
    return False
