"""Damped least-squares inverse kinematics of the arm for a site (scripted grasps, renders)."""

from __future__ import annotations

from collections.abc import Sequence

import mujoco
import numpy as np

from crossdex.scene.builder import ARM_JOINTS


def reach(m: mujoco.MjModel, d: mujoco.MjData, site: str, target: np.ndarray, *, axis: np.ndarray | None = None,
          axis_target: np.ndarray | None = None, also: Sequence[tuple[np.ndarray, np.ndarray]] = (),
          iters: int = 300, damping: float = 1e-2, rest_weight: float = 1e-3) -> float:
    """Move the arm joints in ``d.qpos`` so ``site`` reaches ``target`` and, if given, the site-frame direction
    ``axis`` points along world ``axis_target`` (and each site-frame direction of the pairs in ``also`` along its
    world direction: two pairs fix the site's orientation). Returns the position residual (m)."""
    qadr = np.array([m.jnt_qposadr[m.joint(j).id] for j in ARM_JOINTS])
    dadr = np.array([m.jnt_dofadr[m.joint(j).id] for j in ARM_JOINTS])
    lo, hi = np.array([m.joint(j).range for j in ARM_JOINTS]).T
    jacp, jacr = np.zeros((3, m.nv)), np.zeros((3, m.nv))
    sid = m.site(site).id
    for _ in range(iters):
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        mujoco.mj_jacSite(m, d, jacp, jacr, sid)
        errs, jacs = [np.asarray(target) - d.site_xpos[sid]], [jacp[:, dadr]]
        for a, a_target in ([(axis, axis_target)] if axis is not None else []) + list(also):
            current = d.site_xmat[sid].reshape(3, 3) @ np.asarray(a)
            errs.append(0.3 * np.cross(current, np.asarray(a_target)))
            jacs.append(0.3 * jacr[:, dadr])
        err, J = np.concatenate(errs), np.concatenate(jacs)
        dq = J.T @ np.linalg.solve(J @ J.T + damping * np.eye(len(err)), err) - rest_weight * d.qpos[qadr]
        d.qpos[qadr] = np.clip(d.qpos[qadr] + dq, lo, hi)
    mujoco.mj_kinematics(m, d)
    return float(np.linalg.norm(np.asarray(target) - d.site_xpos[sid]))
