"""Frames for retargeting: human wrist frame -> robot palm frame, and lean palm-frame hand kinematics.

Both sides are expressed relative to a *palm centre* in the robot's palm-link frame:

* robot: ``HandCfg.palm_offset`` in the ``palm_link`` frame (the same point the simulator uses);
* human: the midpoint of the wrist and the middle-finger knuckle (``middle1``), i.e. "halfway
  between the wrist and the knuckles", rotated by :func:`human_to_robot_rotation` and scaled by
  ``retarget.scale``.

The human hand (``crossdex.human``, MANO right hand) has its fingers along ``-x``, the thumb on
``+z`` and the palm facing ``-y``. Each robot hand names, in its YAML ``retarget:`` section, the
palm-link-frame directions of the middle finger (``finger_axis``) and of the palm normal
(``palm_normal``, pointing out of the palm, the side the fingers flex to). The rotation maps
``-x -> finger_axis``, ``-y -> palm_normal`` and ``+z -> finger_axis x palm_normal`` (thumb side).
:func:`measure_alignment` derives these directions from forward kinematics.
"""

from __future__ import annotations

import functools
from collections.abc import Sequence

import numpy as np
import torch

from crossdex.errors import ConfigError, CrossDexError
from crossdex.hands import FINGER_ORDER, HandCfg, load_hand
from crossdex.hands.slots import obs_tip_indices
from crossdex.human.skeleton import MANO_KEYPOINT_NAMES, PoseShapeError

HUMAN_FINGER_AXIS = (-1.0, 0.0, 0.0)  # wrist -> middle finger, MANO frame
HUMAN_PALM_NORMAL = (0.0, -1.0, 0.0)  # out of the palm, MANO frame
HUMAN_FINGERS = FINGER_ORDER
HUMAN_TIP_IDS = tuple(MANO_KEYPOINT_NAMES.index(f"{f}_tip") for f in HUMAN_FINGERS)  # MANO order ids
HUMAN_WRIST_ID = MANO_KEYPOINT_NAMES.index("wrist")
HUMAN_MIDDLE_MCP_ID = MANO_KEYPOINT_NAMES.index("middle1")


def _hand(hand: str | HandCfg) -> HandCfg:
    return load_hand(hand) if isinstance(hand, str) else hand


def rotation_from_axes(finger_axis, palm_normal) -> np.ndarray:
    """Rotation (3, 3) with ``R @ (-x) = finger_axis`` and ``R @ (-y) = palm_normal`` (Gram-Schmidt).

    ``palm_normal`` is made orthogonal to ``finger_axis``; the third column is the right-handed
    completion, so the human thumb side ``+z`` maps to ``finger_axis x palm_normal``.
    """
    f = np.asarray(finger_axis, dtype=np.float64)
    n = np.asarray(palm_normal, dtype=np.float64)
    if f.shape != (3,) or n.shape != (3,):
        raise ConfigError(f"finger_axis and palm_normal need 3 numbers each; got {f.shape} and {n.shape}")
    if np.linalg.norm(f) < 1e-9:
        raise ConfigError("finger_axis must be a non-zero vector")
    f = f / np.linalg.norm(f)
    n = n - f * (f @ n)
    if np.linalg.norm(n) < 1e-6:
        raise ConfigError("palm_normal must not be parallel to finger_axis")
    n = n / np.linalg.norm(n)
    t = np.cross(f, n)
    # Columns are the images of the human x, y, z axes.
    return np.stack([-f, -n, t], axis=1)


def human_to_robot_rotation(hand: str | HandCfg) -> np.ndarray:
    """``R`` (3, 3) taking MANO wrist-frame vectors to the robot's palm-link frame."""
    h = _hand(hand)
    cfg = h.retarget
    if cfg.finger_axis is None or cfg.palm_normal is None:
        raise ConfigError(f"cfg/hands/{h.name}.yaml: retarget.finger_axis and retarget.palm_normal must be set "
                          "(measure them with crossdex.retarget.frames.measure_alignment)")
    return rotation_from_axes(cfg.finger_axis, cfg.palm_normal)


def human_palm_centre(keypoints: torch.Tensor) -> torch.Tensor:
    """Midpoint of the wrist and the middle knuckle of MANO-order keypoints ``(..., 21, 3)``."""
    return 0.5 * (keypoints[..., HUMAN_WRIST_ID, :] + keypoints[..., HUMAN_MIDDLE_MCP_ID, :])


def human_tip_ids(fingers: int | Sequence[str]) -> tuple[int, ...]:
    """MANO keypoint ids of the human fingertips a robot's fingertips follow: ``fingers`` is a hand's ``fingers``
    (one human finger name per robot fingertip, thumb first) or a count of 3 to 5, meaning the first that many of
    thumb, index, middle, ring, little (a five-finger robot follows them all, a four-finger one drops the little)."""
    if isinstance(fingers, int):
        if not 3 <= fingers <= 5:
            raise ConfigError(f"retargeting needs 3 to 5 fingertips, got {fingers}")
        fingers = HUMAN_FINGERS[:fingers]
    bad = [f for f in fingers if f not in HUMAN_FINGERS]
    if bad:
        raise ConfigError(f"human finger {bad[0]!r} is not one of {', '.join(HUMAN_FINGERS)}")
    return tuple(HUMAN_TIP_IDS[HUMAN_FINGERS.index(f)] for f in fingers)


def human_targets(keypoints: torch.Tensor, hand: str | HandCfg, scale: float | None = None) -> torch.Tensor:
    """Human fingertips as robot-palm-frame targets ``(B, F, 3)`` relative to the palm centre.

    ``keypoints``: ``(B, 21, 3)`` MANO-order keypoints in the MANO wrist frame (metres).
    ``scale`` defaults to the hand's ``retarget.scale``.
    """
    cfg = _hand(hand)
    if keypoints.ndim != 3 or tuple(keypoints.shape[1:]) != (21, 3):
        raise PoseShapeError(f"human keypoints must have shape (B, 21, 3); got {tuple(keypoints.shape)}")
    s = cfg.retarget.scale if scale is None else float(scale)
    rot = torch.as_tensor(human_to_robot_rotation(cfg), dtype=keypoints.dtype, device=keypoints.device)
    ids = list(human_tip_ids(cfg.fingers))
    rel = keypoints[:, ids, :] - human_palm_centre(keypoints)[:, None, :]
    return s * rel @ rot.T


# --------------------------------------------------------------------------------------------------
# Palm-frame kinematics
# --------------------------------------------------------------------------------------------------


def _skew(axis: torch.Tensor) -> torch.Tensor:
    """Cross-product matrix of a unit ``axis`` (3,), float64; Rodrigues: R = I + sin q K + (1 - cos q) K^2."""
    x, y, z = (float(v) for v in axis)
    return torch.tensor([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]], dtype=torch.float64)


class PalmFrameKinematics:
    """Fingertips relative to the palm centre in the palm-link frame, with analytic Jacobians.

    Built from the very chain :class:`crossdex.kinematics.HandKinematics` uses (the assembled
    arm + hand URDF the simulator loads); the arm is irrelevant here because no hand joint lies
    between the arm and the palm link (checked). Only the joints on the paths to the fingertips
    are evaluated, with fixed links folded into constant transforms, so a batch of poses costs a
    few dozen small batched matrix products. Inputs are *actuated* joints; coupled joints are
    filled with ``multiplier * driver + offset`` and the Jacobian is chained accordingly.
    """

    def __init__(self, hand: str | HandCfg, dtype: torch.dtype = torch.float64, device: str | torch.device = "cpu"):
        from crossdex.kinematics import HandKinematics  # heavy import (scene builder) kept local

        self.hand = _hand(hand)
        self.dtype, self.device = dtype, torch.device(device)
        hk = HandKinematics(self.hand, dtype=torch.float64)
        self._hk = hk
        chain = hk.chain
        names = chain.get_joint_parameter_names()
        fi = chain.frame_to_idx
        n_frames = chain._num_frames
        parents = chain._direct_parent_idx.tolist()
        jidx = chain.joint_indices.tolist()  # -1 for fixed
        jtype = chain.joint_type_indices.tolist()
        hand_joints = list(self.hand.joints)
        hand_set = set(hand_joints)
        # World transforms at q = 0 (arm and hand), float64.
        t0 = chain.forward_kinematics_tensor(torch.zeros(1, chain.n_joints, dtype=torch.float64))[:, 0]
        palm = fi[self.hand.palm_link]
        tip_frames = [fi[t] for t in self.hand.fingertip_links]

        def moving(f: int) -> bool:
            return jidx[f] >= 0 and names[jidx[f]] in hand_set

        for f in chain.parents_indices[palm].tolist():
            if moving(f):
                raise CrossDexError(f"hand {self.hand.name}: joint {names[jidx[f]]} lies above the palm link")
        for f in range(n_frames):
            if jidx[f] >= 0 and names[jidx[f]] in hand_set and jtype[f] != 1:
                raise CrossDexError(f"hand {self.hand.name}: joint {names[jidx[f]]} is not revolute")
        # Joint nodes: moving frames that are ancestors of some fingertip, in depth order.
        needed: set[int] = set()
        for t in tip_frames:
            needed.update(chain.parents_indices[t].tolist())
        nodes = sorted((f for f in needed if moving(f)), key=lambda f: len(chain.parents_indices[f]))

        def nearest_node(f: int) -> int:
            p = parents[f]
            while p >= 0 and p not in nodes:
                p = parents[p]
            return p

        palm_inv = torch.linalg.inv(t0[palm])
        self._node_parent: list[int] = []
        rot_c, pos_c, axes, node_joint = [], [], [], []
        for f in nodes:
            a = nearest_node(f)
            base = palm_inv if a < 0 else torch.linalg.inv(t0[a])
            rel = base @ t0[f]
            self._node_parent.append(-1 if a < 0 else nodes.index(a))
            rot_c.append(rel[:3, :3])
            pos_c.append(rel[:3, 3])
            axes.append(chain.axes[jidx[f]].to(torch.float64))
            node_joint.append(hand_joints.index(names[jidx[f]]))
        self._tip_parent, tip_off = [], []
        for t in tip_frames:
            a = t if t in nodes else nearest_node(t)
            if a < 0:
                raise CrossDexError(f"hand {self.hand.name}: fingertip {chain.idx_to_frame[t]} has no joint above it")
            self._tip_parent.append(nodes.index(a))
            tip_off.append((torch.linalg.inv(t0[a]) @ t0[t])[:3, 3])
        self.node_names = tuple(chain.idx_to_frame[f] for f in nodes)
        self.node_joint_names = tuple(hand_joints[j] for j in node_joint)
        kw = dict(dtype=dtype, device=self.device)
        self._rot_c = torch.stack(rot_c).to(**kw)
        skew = torch.stack([_skew(a) for a in axes])
        self._rot_ck = (torch.stack(rot_c) @ skew).to(**kw)
        self._rot_ck2 = (torch.stack(rot_c) @ skew @ skew).to(**kw)
        self._pos_c = torch.stack(pos_c).to(**kw)
        self._axes = torch.stack(axes)
        self._axes_t = self._axes.to(**kw)
        self._tip_off = torch.stack(tip_off).to(**kw)
        self.palm_centre = torch.tensor(self.hand.palm_offset, **kw)
        # Joint of each node, as an index into the full hand joint vector (actuated then coupled).
        self._node_joint = torch.tensor(node_joint, dtype=torch.long, device=self.device)
        # d(full)/d(actuated) and the affine map full = E @ act + c.
        n_act, n_dof = self.hand.num_actuated, self.hand.num_dof
        e = torch.zeros(n_dof, n_act, dtype=torch.float64)
        c = torch.zeros(n_dof, dtype=torch.float64)
        e[:n_act, :n_act] = torch.eye(n_act, dtype=torch.float64)
        act_index = {n: i for i, n in enumerate(self.hand.actuated_joints)}
        for i, cj in enumerate(self.hand.coupled_joints):
            e[n_act + i, act_index[cj.driver]] = cj.multiplier
            c[n_act + i] = cj.offset
        self._expand_mat, self._expand_off = e.to(**kw), c.to(**kw)
        self._node_dq = self._expand_mat[self._node_joint]  # (N, n_act): d q_node / d q_act
        # Ancestor mask: node n moves tip k.
        anc = torch.zeros(len(nodes), len(tip_frames), **kw)
        for k, n in enumerate(self._tip_parent):
            while n >= 0:
                anc[n, k] = 1.0
                n = self._node_parent[n]
        self._tip_anc = anc
        # Joint limits of the actuated joints, tightened by the limits of the coupled joints.
        lo_all, hi_all = chain.get_joint_limits()
        lim = {n: (lo_all[i], hi_all[i]) for i, n in enumerate(names)}
        lo = np.array([lim[n][0] for n in self.hand.actuated_joints], dtype=np.float64)
        hi = np.array([lim[n][1] for n in self.hand.actuated_joints], dtype=np.float64)
        for cj in self.hand.coupled_joints:
            i = act_index[cj.driver]
            clo, chi = lim[cj.joint]
            if abs(cj.multiplier) < 1e-9 or not (np.isfinite(clo) and np.isfinite(chi)):
                continue
            a, b = sorted(((clo - cj.offset) / cj.multiplier, (chi - cj.offset) / cj.multiplier))
            nlo, nhi = max(lo[i], a), min(hi[i], b)
            if nlo < nhi:  # never make the box empty (URDF limits can be inconsistent)
                lo[i], hi[i] = nlo, nhi
        self.lower = torch.tensor(lo, **kw)
        self.upper = torch.tensor(hi, **kw)

    @property
    def num_actuated(self) -> int:
        return self.hand.num_actuated

    @property
    def num_fingers(self) -> int:
        return len(self.hand.fingertip_links)

    def finger_chains(self) -> list[list[int]]:
        """Per fingertip (thumb first), the joint-node indices from the palm out to the fingertip's link."""
        chains = []
        for a in self._tip_parent:
            chain = []
            while a >= 0:
                chain.append(a)
                a = self._node_parent[a]
            chains.append(chain[::-1])
        return chains

    def rest(self, batch: int = 1) -> torch.Tensor:
        """Actuated rest configuration ``clip(0, lower, upper)`` repeated ``batch`` times."""
        q = torch.zeros(self.num_actuated, dtype=self.dtype, device=self.device)
        return torch.minimum(torch.maximum(q, self.lower), self.upper).expand(batch, -1).clone()

    def expand(self, q_act: torch.Tensor) -> torch.Tensor:
        """Actuated ``(B, n_act)`` -> all hand joints ``(B, n_dof)`` (registry order)."""
        return q_act @ self._expand_mat.T + self._expand_off

    def _check(self, q_act: torch.Tensor) -> torch.Tensor:
        q_act = torch.as_tensor(q_act, dtype=self.dtype, device=self.device)
        if q_act.ndim != 2 or q_act.shape[1] != self.num_actuated:
            raise PoseShapeError(
                f"{self.hand.name}: actuated joints must have shape (B, {self.num_actuated}); got {tuple(q_act.shape)}"
            )
        return q_act

    def _forward(self, q_act: torch.Tensor):
        q_act = self._check(q_act)
        qn = self.expand(q_act)[:, self._node_joint]  # (B, N)
        b = q_act.shape[0]
        sin, one_minus_cos = torch.sin(qn)[:, :, None, None], (1.0 - torch.cos(qn))[:, :, None, None]
        # Local rotations C @ Rodrigues(axis, q) = C + sin q (C K) + (1 - cos q) (C K^2), all nodes at once.
        local = self._rot_c + sin * self._rot_ck + one_minus_cos * self._rot_ck2  # (B, N, 3, 3)
        rots, poss = [], []
        for n, par in enumerate(self._node_parent):
            if par < 0:
                rots.append(local[:, n])
                poss.append(self._pos_c[n].expand(b, 3))
            else:
                rots.append(torch.bmm(rots[par], local[:, n]))
                poss.append(poss[par] + (rots[par] * self._pos_c[n]).sum(-1))
        return rots, poss

    def link_positions(self, q_act: torch.Tensor) -> torch.Tensor:
        """Joint-node origins ``(B, N, 3)`` relative to the palm centre (for drawing the hand)."""
        _, poss = self._forward(q_act)
        return torch.stack(poss, dim=1) - self.palm_centre

    def points(self, q_act: torch.Tensor) -> torch.Tensor:
        """Fingertips ``(B, F, 3)`` relative to the palm centre, palm-link frame."""
        rots, poss = self._forward(q_act)
        return self._tips(rots, poss) - self.palm_centre

    def _tips(self, rots, poss) -> torch.Tensor:
        tips = [poss[a] + (rots[a] * self._tip_off[k]).sum(-1) for k, a in enumerate(self._tip_parent)]
        return torch.stack(tips, dim=1)

    def points_and_jacobian(self, q_act: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Fingertips ``(B, F, 3)`` and ``d tips / d q_act`` ``(B, F, 3, n_act)`` (geometric Jacobian)."""
        rots, poss = self._forward(q_act)
        tips = self._tips(rots, poss)
        rot = torch.stack(rots, 1)  # (B, N, 3, 3)
        org = torch.stack(poss, 1)  # (B, N, 3)
        z = (rot * self._axes_t[:, None, :]).sum(-1)  # (B, N, 3): joint axes in the palm frame
        # d tip_k / d q_n = z_n x (tip_k - o_n) where node n is above tip k.
        diff = tips[:, None, :, :] - org[:, :, None, :]  # (B, N, F, 3)
        jn = torch.cross(z[:, :, None, :].expand_as(diff), diff, dim=-1) * self._tip_anc[None, :, :, None]
        # Chain to actuated joints: (B, N, F, 3) x (N, n_act) -> (B, F, 3, n_act)
        jac = torch.einsum("bnfc,na->bfca", jn, self._node_dq)
        return tips - self.palm_centre, jac


@functools.cache
def palm_kinematics(hand: str, dtype: torch.dtype = torch.float64) -> PalmFrameKinematics:
    """Cached :class:`PalmFrameKinematics` of a registry hand (CPU)."""
    return PalmFrameKinematics(hand, dtype=dtype)


# --------------------------------------------------------------------------------------------------
# Measuring the alignment and the scale
# --------------------------------------------------------------------------------------------------


def measure_alignment(hand: str | HandCfg, samples: int = 2000, seed: int = 0) -> dict[str, object]:
    """Palm-frame finger axis, palm normal, thumb-side check and size ratio measured by FK.

    * ``finger_axis``: palm centre -> middle fingertip at the rest pose ``clip(0, limits)`` (for a hand without
      one, the tip its observation's middle slot holds, :func:`crossdex.hands.slots.obs_tip_indices`).
    * ``palm_normal``: cross product of the palm-centre -> base vectors of the non-thumb fingers nearest to the
      index and to the little finger (index and little, or ring for four-finger hands), orthogonalised
      against the finger axis; its sign is chosen so that flexing (random configurations within the limits)
      moves the non-thumb fingertips to the palm side on average. ``flex_agreement`` is the cosine between the
      cross-product normal and that mean displacement (1 = perfectly consistent).
    * ``thumb_side``: cosine between ``finger_axis x palm_normal`` and the direction to the thumb
      base, positive for a right hand.
    * ``robot_length`` / ``human_length``: palm centre -> fingertip lengths (thumb first) at rest
      (robot) and in the flat human hand; ``scale_ratio`` is the mean of their per-finger quotients,
      the value ``retarget.scale`` is set to (rounded to 0.01).
    """
    from crossdex.human import forward_kinematics

    kin = PalmFrameKinematics(hand)
    q0 = kin.rest()
    tips0 = kin.points(q0)[0].numpy()
    fingers = kin.hand.fingers
    middle = obs_tip_indices(fingers)[2]
    f = tips0[middle] / np.linalg.norm(tips0[middle])
    links = kin.link_positions(q0)[0].numpy()

    def base_of(k: int) -> np.ndarray:  # the first joint node on the path to tip k
        n = kin._tip_parent[k]
        while kin._node_parent[n] >= 0:
            n = kin._node_parent[n]
        return links[n]

    others = sorted((FINGER_ORDER.index(name), i) for i, name in enumerate(fingers) if name != "thumb")
    n = np.cross(base_of(others[0][1]), base_of(others[-1][1]))
    n = n - f * (f @ n)
    n = n / np.linalg.norm(n)
    g = torch.Generator().manual_seed(seed)
    u = torch.rand(samples, kin.num_actuated, generator=g, dtype=torch.float64)
    q = kin.lower + u * (kin.upper - kin.lower)
    disp = (kin.points(q) - kin.points(q0))[:, 1:].mean(dim=(0, 1)).numpy()
    disp = disp - f * (f @ disp)
    agree = float(n @ disp / (np.linalg.norm(disp) + 1e-12))
    if agree < 0:
        n, agree = -n, -agree
    thumb = base_of(0)
    thumb = thumb - f * (f @ thumb)
    thumb_side = float(np.cross(f, n) @ thumb / (np.linalg.norm(thumb) + 1e-12))
    kp = forward_kinematics(torch.zeros(45, dtype=torch.float64))
    ids = list(human_tip_ids(fingers))
    human_len = torch.linalg.norm(kp[ids] - human_palm_centre(kp), dim=-1).numpy()
    robot_len = np.linalg.norm(tips0, axis=-1)
    return {
        "finger_axis": f.tolist(),
        "palm_normal": n.tolist(),
        "flex_agreement": agree,
        "thumb_side": thumb_side,
        "robot_length": robot_len.tolist(),
        "human_length": human_len.tolist(),
        "scale_ratio": float(np.mean(robot_len / human_len)),
    }
