"""The cross-embodiment grasp-and-lift environment on MuJoCo Warp (rsl-rl ``VecEnv``).

``num_envs`` envs are split over ``cfg.hands`` in contiguous blocks; each hand is one MuJoCo Warp model with its
own worlds (:class:`HandGroup`). Everything is a torch tensor on ``cfg.device``.

Step order (``step``):
1. clip actions to [-1, 1]; arm targets scaled to the joint limits (``arm_action: delta``: the arm targets move by
   ``arm_delta_scale * a`` instead, unsmoothed; ``cartesian``: by the joint step of a palm twist,
   :mod:`crossdex.envs.arm_control`); hand targets from eigengrasps through the hand's retarget network
   (or raw), clamped; targets smoothed with the moving average; written to ``ctrl``;
2. ``substeps`` physics steps per hand, then kinematics, so poses below match the new ``qpos``;
3. reward terms, success counter, terminations (success, object fell) and time-outs;
4. worlds with non-finite or exploding state are reset and counted (``extras["log"]["Env/exploded"]``); worlds
   whose contact or constraint buffers ran full are counted too (``Env/buffer_overflow``, :class:`BufferMonitor`);
5. finished envs are reset (state written, kinematics recomputed), then observations are built: the returned
   observations of a finished env are its first of the next episode.

A step makes no host sync apart from the episode statistics every ``log_every`` steps (:class:`EpisodeStats`):
resets are computed for every world and written where an env is done (``torch.where``), so on the GPU the CPU
keeps queueing kernels ahead of the device (``tools/count_step_ops.py`` counts ops and syncs).

Observation groups: ``policy`` (teacher) = arm joints scaled to [-1, 1] (6) + palm and thumb/index/middle/ring
tips in the arm base frame (15; a hand without some of these fingers repeats its nearest finger there,
:func:`crossdex.hands.slots.obs_tip_indices`) + object position and quaternion in the arm base frame (7) + last
action; ``student`` = the same with the object pose replaced by the object point cloud (flattened
``num_points x 3``). Optional terms (``obs_hand_dof``: the hand's joints padded to 22, ``obs_embodiment_label``: a
one-hot of 16 slots, ``obs_mount_offset``) are appended to both; their widths are fixed (:mod:`crossdex.hands.slots`),
so one policy's input has the same width for every hand and every registry.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import replace

import torch
from tensordict import TensorDict

try:  # rsl-rl's contract; the env works without rsl-rl installed too
    from rsl_rl.env import VecEnv
except ImportError:  # pragma: no cover
    VecEnv = object  # type: ignore[misc,assignment]

from crossdex.envs.actions import (EigengraspActions, load_retargeter, require_retarget_nets, scale_to_limits,
                                   unscale_from_limits)
from crossdex.envs.arm_control import joint_step, palm_jacobian, twist_scales
from crossdex.envs.buffer_monitor import BufferMonitor
from crossdex.envs.config import START_KEYS, GraspEnvCfg, start_values
from crossdex.envs.episode_stats import EpisodeStats
from crossdex.envs.hand_group import NUM_OBS_TIPS, HandGroup
from crossdex.envs.pointcloud import object_point_cloud
from crossdex.envs.rewards import fall_term, lifted, near_object, reward_terms
from crossdex.envs.start_states import ObjectBanks, StartStates, load_start_states
from crossdex.errors import ConfigError
from crossdex.hands import load_hand
from crossdex.hands.slots import MAX_HAND_DOF, check_hand_dof, label_slots, one_hot_labels
from crossdex.scene.config import SceneCfg, load_scene_cfg
from crossdex.sim.precompile import setup_together
from crossdex.sim.step_graph import StepGraph
from crossdex.utils.math import quat_apply, quat_conj, quat_mul

NUM_ARM = 6


def split_envs(num_envs: int, parts: int) -> list[int]:
    """Equal shares, the remainder going to the first parts."""
    base, extra = divmod(num_envs, parts)
    return [base + (i < extra) for i in range(parts)]


class GraspEnv(VecEnv):
    def __init__(self, cfg: GraspEnvCfg, scene: SceneCfg | None = None):
        self.cfg = cfg
        self.scene = load_scene_cfg() if scene is None else scene
        self.device = torch.device(cfg.device)
        self.num_envs = cfg.num_envs
        self.max_episode_length = cfg.episode_length
        self.success_steps = cfg.success_steps
        self.success_rule = cfg.success_rule  # evaluations set both (crossdex.rl.evaluate)
        self.hands = [load_hand(h) for h in cfg.hands]
        if cfg.action_mode == "eigengrasp":  # every hand without a usable retarget net in one error, before compiling
            require_retarget_nets(cfg.hands, cfg.num_eigengrasps, cfg.retarget_objective, cfg.allow_standin_retarget)
        counts = split_envs(cfg.num_envs, len(self.hands))
        self.slices = [slice(sum(counts[:i]), sum(counts[: i + 1])) for i in range(len(counts))]
        self.groups = [HandGroup(h, cfg.objects, n, self.scene, cfg.device, cfg.object_scales or (1.0,),
                                 defer_setup=True) for h, n in zip(self.hands, counts)]
        # every hand's kernels compiled together, from scene.compile_workers threads (crossdex.sim.precompile)
        self.compile_report = setup_together([g.sim for g in self.groups], self.scene.compile_workers)
        if self.compile_report is not None and self.compile_report.seconds > 5:  # a first run, not a cached one
            r = self.compile_report
            print(f"[env] {r.modules} kernel modules of {len(self.groups)} hand models compiled together "
                  f"({r.workers} threads): {r.seconds:.0f} s", flush=True)
        # object_index[e]: which of cfg.objects env e holds (every hand's worlds are split over all objects);
        # object_scale[e]: the size of that object (object_scales; 1 without scale randomization)
        self.object_index = torch.cat([g.world_object for g in self.groups]).to(self.device)
        self.object_scale = torch.cat([g.world_scale for g in self.groups]).to(self.device)
        self.gen = torch.Generator(device=self.device).manual_seed(cfg.seed)

        # fixed widths, whatever the registry holds (crossdex.hands.slots): the raw joint block and the hand label
        self.max_hand_dof = MAX_HAND_DOF
        raw_terms = ["action_mode raw"] * (cfg.action_mode == "raw") + ["obs_hand_dof"] * cfg.obs_hand_dof
        for h in self.hands:
            for term in raw_terms:
                check_hand_dof(h.name, h.num_dof, term)
        self.hand_index = torch.cat([torch.full((n,), i, device=self.device) for i, n in enumerate(counts)])
        slots = label_slots([h.name for h in self.hands], [h.label_slot for h in self.hands])
        self.embodiment_label = one_hot_labels(slots, self.hand_index)

        if cfg.action_mode == "eigengrasp":
            self.eigen = EigengraspActions(cfg.num_eigengrasps, self.device)
            self.num_actions = NUM_ARM + cfg.num_eigengrasps
            self.retargeters = [load_retargeter(g.hand, cfg.num_eigengrasps, cfg.retarget_objective, g.hand_lo,
                                                g.hand_hi, self.device, cfg.allow_standin_retarget)
                                for g in self.groups]
        else:
            self.num_actions = NUM_ARM + self.max_hand_dof

        base_pos = torch.tensor(self.scene.arm_base_pos, device=self.device, dtype=torch.float32)
        base_quat = torch.tensor(self.scene.arm_base_quat, device=self.device, dtype=torch.float32)
        self._base_pos, self._base_quat_inv = base_pos, quat_conj(base_quat)
        self._object_start = torch.tensor(self.scene.object_pos, device=self.device, dtype=torch.float32)
        self._twist_scale = twist_scales(cfg.arm_linear_scale, cfg.arm_angular_scale, self.device)
        if cfg.arm_action == "cartesian" and not all(g.arm_is_hinge for g in self.groups):
            raise ConfigError("arm_action cartesian needs hinge arm joints; the scene's arm has others")
        self._rest_hand_q = [self._rest_hand_pose(g) for g in self.groups]
        self.points = None  # (num_objects, 4096, 3) object-frame surface points
        if cfg.student_obs:
            self.points = torch.stack([object_point_cloud(o) for o in cfg.objects]).to(self.device)

        n, dev = self.num_envs, self.device
        self.actions = torch.zeros(n, self.num_actions, device=dev)
        self.targets = [torch.zeros(g.num_envs, g.ctrl.shape[1], device=dev) for g in self.groups]
        self.episode_length_buf = torch.zeros(n, dtype=torch.long, device=dev)
        self.lift_count = torch.zeros(n, dtype=torch.long, device=dev)
        # success_rule forced_lift: envs whose targets are frozen since their first lifted step, and those targets
        self.holding = torch.zeros(n, dtype=torch.bool, device=dev)
        self.frozen_targets = [torch.zeros_like(t) for t in self.targets]
        self.object_xy0 = torch.zeros(n, 2, device=dev)
        self.mount_offset = torch.zeros(n, 3, device=dev)
        self.mass_scale = torch.ones(n, device=dev)  # the object's sampled mass factor (mass_range)
        self.episode_sums = {k: torch.zeros(n, device=dev) for k in ("r_dis", "r_height", "r_xy", "r_success",
                                                                      "r_fall")}
        self.point_ids = torch.zeros(n, cfg.num_points, dtype=torch.long, device=dev)
        self.episode_stats = EpisodeStats([h.name for h in self.hands], self.hand_index, list(self.episode_sums),
                                          cfg.log_every)
        # each group's fresh start before its noise: qpos (qpos0, the hand at rest, the object upright at its
        # nominal start) and the hand's targets
        self._start_qpos, self._start_hand_targets = [], []
        self._arm_rest = torch.tensor(cfg.arm_rest_pose, dtype=torch.float32, device=dev)
        self._start_key = start_values(cfg, {})  # the start distribution in force (part of a step graph's key)
        for i, g in enumerate(self.groups):
            q = torch.tensor(g.mjm.qpos0, dtype=torch.float32, device=dev)
            q[g.hand_qadr] = self._rest_hand_q[i]
            q[g.obj_qadr:g.obj_qadr + 7] = torch.cat([self._object_start, torch.tensor([1.0, 0, 0, 0], device=dev)])
            self._start_qpos.append(q.expand(g.num_envs, -1).contiguous())
            self._start_hand_targets.append(self._rest_hand_q[i][g.driven_idx].expand(g.num_envs, -1).contiguous())
        self.common_step = 0
        self.buffers = BufferMonitor(self.groups)
        # Share of resets that start from a captured grasp (cfg.start_state_fraction; evaluations set it to 0).
        # start_states[i]: the banks of group i's hand on every one of cfg.objects (a world starts from its own
        # object's).
        self.start_state_fraction = cfg.start_state_fraction
        self.start_states: list[ObjectBanks] | None = None
        if cfg.start_state_fraction > 0:
            self.start_states = [ObjectBanks.concat([self._start_bank(obj, g) for obj in cfg.objects])
                                 for g in self.groups]
        self.reset(torch.arange(n, device=dev))
        self._obs = self._observations()
        # scene.step_graph: every step after a few eager ones replays one CUDA graph (crossdex.sim.step_graph)
        self.step_graph = (StepGraph([g.sim for g in self.groups], self.gen, replace_generator=self._set_generator)
                           if self.scene.step_graph else None)

    def _start_bank(self, obj: str, g: HandGroup) -> StartStates:
        """``obj``'s captured states of ``g``'s hand with last actions in this env's action space. The banks are
        captured with eigengrasp actions: kept when the widths match; in raw mode (the MT-Raw baselines) the hand's
        joint targets normalised to its limits, padded; with another number of eigengrasps, zero hand actions."""
        bank = load_start_states(obj, g.hand.name, g.mjm.nq, g.mjm.nv, g.ctrl.shape[1], None,
                                 self.cfg.start_state_stages).to(self.device)
        if self.cfg.action_mode == "eigengrasp" and bank.actions.shape[1] == self.num_actions:
            return bank
        hand = torch.zeros(len(bank), self.num_actions - NUM_ARM, device=self.device)
        if self.cfg.action_mode == "raw":
            q = bank.qpos[:, g.hand_qadr].clone()
            q[:, g.driven_idx] = bank.targets[:, NUM_ARM:]
            hand[:, :g.num_dof] = unscale_from_limits(q, g.hand_lo, g.hand_hi).clamp(-1.0, 1.0)
        return replace(bank, actions=torch.cat([bank.actions[:, :NUM_ARM], hand], dim=-1))

    def _set_generator(self, gen: torch.Generator) -> None:
        self.gen = gen

    # ----------------------------------------------------------------------------------------- state
    def _rest_hand_pose(self, g: HandGroup) -> torch.Tensor:
        return self._coupled_hand_pose(g, torch.zeros(g.num_dof, device=self.device))

    def _coupled_hand_pose(self, g: HandGroup, q: torch.Tensor) -> torch.Tensor:
        """Hand joint positions ``q`` (..., num_dof) with every coupled joint set from its driver, within the limits."""
        q = q.clone()
        index = {name: i for i, name in enumerate(g.info.hand_joints)}
        for c in g.hand.coupled_joints:
            q[..., index[c.joint]] = c.multiplier * q[..., index[c.driver]] + c.offset
        return torch.minimum(torch.maximum(q, g.hand_lo), g.hand_hi)

    def _reset_hand_q(self, i: int, g: HandGroup) -> torch.Tensor:
        """(n, num_dof) hand starts of group ``i``: the rest pose plus ``reset_hand_noise`` x ([lower, upper] - rest),
        uniform per joint (the official code's ``resetDofPosRandomInterval`` on the hand joints)."""
        rest = self._rest_hand_q[i].expand(g.num_envs, -1)
        u = torch.rand(g.num_envs, g.num_dof, device=self.device, generator=self.gen)
        noisy = rest + self.cfg.reset_hand_noise * (g.hand_lo - rest + (g.hand_hi - g.hand_lo) * u)
        return self._coupled_hand_pose(g, noisy)

    def _to_base(self, p: torch.Tensor) -> torch.Tensor:
        return quat_apply(self._base_quat_inv.expand(*p.shape[:-1], 4), p - self._base_pos)

    def state(self) -> dict[str, torch.Tensor]:
        """World-frame quantities of every env, concatenated over hands (views are copied)."""
        palm, tips, tip_mean, obj_pos, obj_quat, arm_q, hand_q = [], [], [], [], [], [], []
        obj_point, height = [], []
        use_com = self.cfg.reward.object_point == "com"
        for g in self.groups:
            palm.append(g.site_xpos[:, g.palm_site])
            tip_mean.append(g.site_xpos[:, g.all_tip_sites])  # all fingertips of the hand, for the reward
            tips.append(g.site_xpos[:, g.tip_sites])
            obj_pos.append(g.xpos[:, g.obj_body])
            obj_quat.append(g.xquat[:, g.obj_body])
            if use_com:
                obj_point.append(g.xipos[:, g.obj_body])
                height.append(g.xipos[:, g.obj_body, 2] - g.obj_com_local[:, 2])
            else:
                obj_point.append(g.xpos[:, g.obj_body])
                height.append(g.xpos[:, g.obj_body, 2])
            arm_q.append(g.qpos[:, g.arm_qadr])
            pad = torch.zeros(g.num_envs, self.max_hand_dof, device=self.device)
            pad[:, : g.num_dof] = g.qpos[:, g.hand_qadr]
            hand_q.append(pad)
        point = torch.cat(obj_point)
        tip_dist = torch.cat([(t - o[:, None]).norm(dim=-1).mean(-1) for t, o in zip(tip_mean, obj_point)])
        return {"palm": torch.cat(palm), "tips": torch.cat(tips), "object_pos": torch.cat(obj_pos),
                "object_quat": torch.cat(obj_quat), "object_point": point, "height": torch.cat(height),
                "arm_q": torch.cat(arm_q), "hand_q": torch.cat(hand_q), "tip_dist": tip_dist,
                "palm_dist": (torch.cat(palm) - point).norm(dim=-1)}

    # ----------------------------------------------------------------------------------------- observations
    def _resample_now(self) -> bool:
        """Whether the student's point cloud is drawn anew at this step (every ``resample_points_every`` steps)."""
        return self.points is not None and self.common_step % self.cfg.resample_points_every == 0

    def _observations(self, resample: bool | None = None) -> TensorDict:
        """The observation groups; ``resample``: draw the point cloud's points anew (default: if it is time)."""
        resample = self._resample_now() if resample is None else resample
        s = self.state()
        arm = torch.cat([unscale_from_limits(s["arm_q"][self.slices[i]], g.arm_lo, g.arm_hi)
                         for i, g in enumerate(self.groups)])
        keypoints = self._to_base(torch.cat([s["palm"][:, None], s["tips"]], dim=1)).flatten(1)
        obj_pos = self._to_base(s["object_pos"])
        obj_quat = quat_mul(self._base_quat_inv.expand(self.num_envs, 4), s["object_quat"])
        extra = []
        if self.cfg.obs_hand_dof:
            extra.append(s["hand_q"])
        if self.cfg.obs_embodiment_label:
            extra.append(self.embodiment_label)
        if self.cfg.obs_mount_offset:
            extra.append(self.mount_offset)
        clip = self.cfg.obs_clip
        groups = {"policy": torch.cat([arm, keypoints, obj_pos, obj_quat, self.actions, *extra], dim=-1)}
        if self.points is not None:
            if resample:
                self.point_ids.copy_(torch.randint(0, self.points.shape[1], self.point_ids.shape,
                                                   device=self.device, generator=self.gen))
            local = self.points[self.object_index[:, None], self.point_ids]  # (N, P, 3) object frame, scale 1
            if self.cfg.object_scales is not None:
                local = local * self.object_scale[:, None, None]
            quat = s["object_quat"][:, None].expand(-1, local.shape[1], 4)
            world = quat_apply(quat, local) + s["object_pos"][:, None]
            cloud = self._to_base(world).flatten(1)
            groups["student"] = torch.cat([arm, keypoints, cloud, self.actions, *extra], dim=-1)
        return TensorDict({k: torch.nan_to_num(v).clamp(-clip, clip) for k, v in groups.items()},
                          batch_size=[self.num_envs], device=self.device)

    def get_observations(self) -> TensorDict:
        return self._obs

    def get_observations_after_reset(self) -> TensorDict:
        """Rebuild the observations after a direct :meth:`reset` call (``step`` does this itself)."""
        self._obs = self._observations()
        return self._obs

    # ----------------------------------------------------------------------------------------- actions
    def hand_targets(self, i: int, g: HandGroup, a_hand: torch.Tensor) -> torch.Tensor:
        """Joint targets of hand group ``i``'s actuated joints (``g.driven_idx`` order) for normalised hand actions
        ``a_hand`` (n, k or the raw width), before smoothing."""
        return self.hand_joint_targets(i, g, a_hand)[:, g.driven_idx]

    def hand_joint_targets(self, i: int, g: HandGroup, a_hand: torch.Tensor) -> torch.Tensor:
        """Every hand joint's position (``g.info.hand_joints`` order, coupled ones included) that hand group ``i``'s
        normalised hand actions ``a_hand`` ask for, within the joint limits."""
        if self.cfg.action_mode == "eigengrasp":
            q = self.retargeters[i](self.eigen.pose(a_hand))
        else:
            q = scale_to_limits(a_hand[:, : g.num_dof], g.hand_lo, g.hand_hi)
        return torch.minimum(torch.maximum(q, g.hand_lo), g.hand_hi)

    def _apply_actions(self, actions: torch.Tensor) -> None:
        alpha = self.cfg.action_moving_average
        for i, g in enumerate(self.groups):
            a, prev = actions[self.slices[i]], self.targets[i]
            if self.cfg.arm_action != "absolute":  # unsmoothed: the step is the action
                arm = prev[:, :NUM_ARM] + self._arm_step(i, g, a[:, :NUM_ARM])
                arm = torch.minimum(torch.maximum(arm, g.arm_lo), g.arm_hi)
            else:
                arm = alpha * scale_to_limits(a[:, :NUM_ARM], g.arm_lo, g.arm_hi) + (1.0 - alpha) * prev[:, :NUM_ARM]
            hand = alpha * self.hand_targets(i, g, a[:, NUM_ARM:]) + (1.0 - alpha) * prev[:, NUM_ARM:]
            targets = torch.cat([arm, hand], dim=-1)
            if self.success_rule == "forced_lift":  # envs in a hold keep their frozen targets
                targets = torch.where(self.holding[self.slices[i], None], self.frozen_targets[i], targets)
            prev.copy_(targets)
            g.ctrl.copy_(prev)

    def palm_jacobians(self) -> torch.Tensor:
        """(num_envs, 6, 6) Jacobians of every env's palm twist (linear; angular, arm base frame) over its arm
        joints, at the current state (what ``arm_action: cartesian`` inverts)."""
        return torch.cat([self._palm_jacobian(g) for g in self.groups])

    def _palm_jacobian(self, g: HandGroup) -> torch.Tensor:
        return palm_jacobian(g.xanchor[:, g.arm_jid], g.xaxis[:, g.arm_jid], g.site_xpos[:, g.palm_site],
                             self._base_quat_inv)

    def _arm_step(self, i: int, g: HandGroup, a_arm: torch.Tensor) -> torch.Tensor:
        """The arm targets' step (rad) of group ``i`` for arm actions ``a_arm`` (``delta`` or ``cartesian``)."""
        if self.cfg.arm_action == "delta":
            return self.cfg.arm_delta_scale * a_arm
        return joint_step(self._palm_jacobian(g), a_arm * self._twist_scale, self.cfg.arm_ik_damping,
                          self.cfg.arm_delta_scale)

    def arm_actions_for(self, arm_targets: torch.Tensor) -> torch.Tensor:
        """The normalised arm actions (num_envs, 6) that drive every env's arm targets towards ``arm_targets``
        (normalised to the joint limits, as absolute arm actions are): those targets themselves with
        ``arm_action: absolute``; with ``delta`` the joint step towards them and with ``cartesian`` the palm twist
        of that step (to first order), clipped to [-1, 1] (scripted controllers)."""
        if self.cfg.arm_action == "absolute":
            return arm_targets
        steps = []
        for i, g in enumerate(self.groups):
            dq = scale_to_limits(arm_targets[self.slices[i]], g.arm_lo, g.arm_hi) - self.targets[i][:, :NUM_ARM]
            if self.cfg.arm_action == "delta":
                steps.append(dq / self.cfg.arm_delta_scale)
            else:
                steps.append((self._palm_jacobian(g) @ dq[..., None]).squeeze(-1) / self._twist_scale)
        return torch.cat(steps).clamp(-1.0, 1.0)

    # ----------------------------------------------------------------------------------------- step
    def step(self, actions: torch.Tensor) -> tuple[TensorDict, torch.Tensor, torch.Tensor, dict]:
        # Buffers are updated in place: rsl-rl steps under torch.inference_mode, resets may happen outside it (and
        # scene.step_graph replays a graph that refers to them by address).
        self.actions.copy_(actions.to(self.device, torch.float32).clamp(-1.0, 1.0))
        self.common_step += 1
        resample = self._resample_now()
        with torch.no_grad():
            if self.step_graph is None:
                obs, reward, done, extras = self._step_on_device(resample)
            else:  # the Python-level choices of the step are part of its graph's key
                key = (resample, self.success_rule, self.success_steps, self.start_state_fraction, self._start_key)
                obs, reward, done, extras = self.step_graph.run(key, lambda: self._step_on_device(resample))
        extras["log"].update(self.episode_stats.take(self.common_step))  # a host sync every log_every steps
        self._obs = obs
        return obs, reward, done, extras

    def step_physics(self) -> None:
        """``substeps`` physics steps of every hand's model, queued per model (with scene.stream_per_model the hands'
        kernels overlap), then joined back into torch's stream."""
        for g in self.groups:
            g.sim.step(join=False)
        for g in self.groups:
            g.sim.join()

    def _step_on_device(self, resample: bool) -> tuple[TensorDict, torch.Tensor, torch.Tensor, dict]:
        """Everything a step does on the device, without host syncs: actions, physics, reward, termination,
        resets and the next observations (what ``scene.step_graph`` captures)."""
        self._apply_actions(self.actions)
        self.step_physics()
        buffer_log = self.buffers.update()
        self.episode_length_buf += 1
        s = self.state()
        height = s["height"]
        xy_dist = (s["object_pos"][:, :2] - self.object_xy0).norm(dim=-1)
        lift = lifted(height, s["tip_dist"], s["palm_dist"], xy_dist, self.cfg.reward)
        near = near_object(s["tip_dist"], s["palm_dist"], self.cfg.reward)
        success, hold_over = self._count_success(lift, near)
        terms = reward_terms(s["tip_dist"], s["palm_dist"], height, xy_dist, success, self.cfg.reward)
        fell = height < self.cfg.fall_height
        terms["r_fall"] = fall_term(fell, self.cfg.reward)
        reward = sum(terms.values())
        time_out = self.episode_length_buf >= self.max_episode_length
        exploded = self._exploded()
        reward = torch.where(exploded, torch.zeros_like(reward), torch.nan_to_num(reward))
        terminated = success | hold_over | fell | exploded
        done = terminated | time_out
        for k, v in terms.items():
            self.episode_sums[k].add_(torch.nan_to_num(v))
        fell = fell & ~exploded
        self.episode_stats.add(done, success, fell, self.episode_length_buf, self.episode_sums)
        log = {f"Reward/{k}": v.mean() for k, v in terms.items()}
        log["Env/exploded"] = exploded.float().sum()
        extras = {"time_outs": time_out & ~terminated, "log": {**log, **buffer_log}, "success": success,
                  "fell": fell}
        self._reset_where(done)
        return self._observations(resample), reward, done, extras

    def _count_success(self, lift: torch.Tensor, near: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """``(success, hold over)`` per env after this step's ``lift`` (object in the goal band, hand near it) under
        ``self.success_rule``; a forced-lift hold that ends with the hand away from the object is over unsuccessful."""
        if self.success_rule != "forced_lift":
            kept = self.lift_count if self.success_rule == "cumulative" else torch.zeros_like(self.lift_count)
            self.lift_count.copy_(torch.where(lift, self.lift_count + 1, kept))
            return self.lift_count >= self.success_steps, torch.zeros_like(lift)
        self.lift_count.add_(self.holding.long())  # frozen steps done
        start = lift & ~self.holding
        for i, g in enumerate(self.groups):  # the official test: freeze the arm where it is, the hand where driven
            local = start[self.slices[i]]
            arm_now = g.qpos[:, g.arm_qadr]
            frozen = torch.cat([arm_now, self.targets[i][:, NUM_ARM:]], dim=-1)
            self.frozen_targets[i].copy_(torch.where(local[:, None], frozen, self.frozen_targets[i]))
        self.holding.logical_or_(start)
        over = self.holding & (self.lift_count >= self.success_steps)
        return over & near, over & ~near

    def _exploded(self) -> torch.Tensor:
        ok = []  # a NaN velocity fails the <= test too
        for g in self.groups:
            ok.append((g.qvel.abs() <= self.cfg.max_joint_velocity).all(-1) & torch.isfinite(g.qpos).all(-1))
        return ~torch.cat(ok)

    # ----------------------------------------------------------------------------------------- reset
    def reset(self, env_ids: torch.Tensor) -> None:
        """Reset the given envs (global indices); other envs are left untouched."""
        mask = torch.zeros(self.num_envs, dtype=torch.bool, device=self.device)
        self._reset_where(mask.index_fill_(0, env_ids.to(self.device), True))

    def _reset_where(self, mask: torch.Tensor) -> None:
        """Reset the envs where ``mask`` is true. A fresh start is drawn for every world and written only where the
        mask is set, so the number of ops does not depend on it and nothing waits for the device."""
        cfg = self.cfg
        for i, g in enumerate(self.groups):
            sl, n = self.slices[i], g.num_envs
            m = mask[sl]
            mc = m[:, None]
            u = torch.rand(n, NUM_ARM + 3, device=self.device, generator=self.gen)  # arm, object xy, start state
            qpos = self._start_qpos[i].clone()
            arm = self._reset_arm_q(g, u[:, :NUM_ARM])
            qpos[:, g.arm_qadr] = arm
            xy = qpos[:, g.obj_qadr:g.obj_qadr + 2]
            xy.add_(u[:, NUM_ARM:NUM_ARM + 2], alpha=2 * cfg.reset_object_xy_noise).sub_(cfg.reset_object_xy_noise)
            qvel = torch.zeros_like(g.qvel)
            offset = torch.randn(n, 3, device=self.device, generator=self.gen) * cfg.mount_noise_std
            hand_targets = self._start_hand_targets[i]
            if cfg.reset_hand_noise > 0.0:
                hand = self._reset_hand_q(i, g)
                qpos[:, g.hand_qadr] = hand
                hand_targets = hand[:, g.driven_idx]
            targets = torch.cat([arm, hand_targets], dim=-1)
            xy0, actions = xy, torch.zeros(n, self.num_actions, device=self.device)
            if self.start_states is not None and self.start_state_fraction > 0:
                grasp = m & (u[:, -1] < self.start_state_fraction)
                bank, pick = self.start_states[i].states, self.start_states[i].sample(g.world_object, self.gen)
                gc = grasp[:, None]
                qpos, qvel = torch.where(gc, bank.qpos[pick], qpos), torch.where(gc, bank.qvel[pick], qvel)
                targets = torch.where(gc, bank.targets[pick], targets)
                offset = torch.where(gc, bank.mount_offset[pick], offset)
                xy0 = torch.where(gc, bank.object_xy0[pick], xy0)
                grasp_actions = bank.actions[pick].clone()
                if cfg.arm_action != "absolute":  # the bank's arm actions are absolute; a held grasp's step is 0
                    grasp_actions[:, :NUM_ARM].zero_()
                actions = torch.where(gc, grasp_actions, actions)
            g.qpos.copy_(torch.where(mc, qpos, g.qpos))
            g.qvel.copy_(torch.where(mc, qvel, g.qvel))
            g.qacc_warmstart.masked_fill_(mc, 0.0)
            mount = g.body_pos[:, g.mount_body]
            mount.copy_(torch.where(mc, g.mount_nominal + offset, mount))
            if cfg.friction_range is not None:
                lo, hi = cfg.friction_range
                scale = lo + (hi - lo) * torch.rand(n, 1, device=self.device, generator=self.gen)
                fr = g.geom_friction[:, g.obj_geoms, 0]
                g.geom_friction[:, g.obj_geoms, 0] = torch.where(mc, g.obj_friction0[:, 0] * scale, fr)
            if cfg.mass_range is not None:
                self._randomize_mass(g, m, self.mass_scale[sl])
            self.targets[i].copy_(torch.where(mc, targets, self.targets[i]))
            g.ctrl.copy_(torch.where(mc, targets, g.ctrl))
            self.mount_offset[sl] = torch.where(mc, offset, self.mount_offset[sl])
            self.object_xy0[sl] = torch.where(mc, xy0, self.object_xy0[sl])
            self.actions[sl] = torch.where(mc, actions, self.actions[sl])
            g.sim.kinematics()  # every world: unchanged ones get the poses they already have
        self.episode_length_buf.masked_fill_(mask, 0)
        self.lift_count.masked_fill_(mask, 0)
        self.holding.masked_fill_(mask, False)
        for v in self.episode_sums.values():
            v.masked_fill_(mask, 0.0)

    def _reset_arm_q(self, g: HandGroup, u: torch.Tensor) -> torch.Tensor:
        """Arm poses around ``arm_rest_pose`` from uniform samples ``u`` (n, 6) in [0, 1): uniform within
        +-``reset_arm_noise`` rad (unit ``rad``), or within ``reset_arm_noise`` x [lower, upper] of each joint's limits
        (unit ``range``: the official code's ``resetDofPosRandomInterval``); clamped to the limits."""
        lo, hi = (g.arm_lo, g.arm_hi) if self.cfg.reset_arm_noise_unit == "range" else (-1.0, 1.0)
        q = self._arm_rest + self.cfg.reset_arm_noise * (lo + (hi - lo) * u)
        return torch.minimum(torch.maximum(q, g.arm_lo), g.arm_hi)

    @contextmanager
    def start_distribution(self, settings: dict[str, object]) -> Iterator["GraspEnv"]:
        """Inside, resets draw the arm and hand from ``settings`` (keys of :data:`START_KEYS`, e.g. a named start of
        cfg/starts.yaml) instead of the env's own; an empty mapping changes nothing."""
        unknown = sorted(set(settings) - set(START_KEYS))
        if unknown:
            raise ConfigError(f"start settings {unknown} are not start keys; valid: {', '.join(START_KEYS)}")
        saved = self.cfg, self._arm_rest, self._start_key
        self._start_key = start_values(self.cfg, settings)
        self.cfg = replace(self.cfg, **dict(zip(START_KEYS, self._start_key)))
        self._arm_rest = torch.tensor(self.cfg.arm_rest_pose, dtype=torch.float32, device=self.device)
        try:
            yield self
        finally:
            self.cfg, self._arm_rest, self._start_key = saved

    @contextmanager
    def rest_pose_starts(self) -> Iterator["GraspEnv"]:
        """Inside, every reset starts from the rest pose whatever ``start_state_fraction`` (evaluations, recordings)."""
        saved, self.start_state_fraction = self.start_state_fraction, 0.0
        try:
            yield self
        finally:
            self.start_state_fraction = saved

    def _randomize_mass(self, g: HandGroup, m: torch.Tensor, mass_scale: torch.Tensor) -> None:
        """Where ``m``: scale the object's mass and inertia (same shape, other density) by U(mass_range), and write
        the factors into ``mass_scale`` (the group's rows of :attr:`mass_scale`)."""
        lo, hi = self.cfg.mass_range
        scale = lo + (hi - lo) * torch.rand(g.num_envs, device=self.device, generator=self.gen)
        scale = torch.where(m, scale, mass_scale)
        mass_scale.copy_(scale)
        mass = g.obj_mass0 * scale
        g.body_mass[:, g.obj_body] = mass
        g.body_inertia[:, g.obj_body] = g.obj_inertia0 * scale[:, None]
        g.body_subtreemass[:, g.obj_body] = mass
        g.body_subtreemass[:, 0] = g.world_subtreemass0 + mass - g.obj_mass0

    def close(self) -> None:
        self.groups.clear()

    @property
    def envs_per_hand(self) -> dict[str, slice]:
        return {h.name: sl for h, sl in zip(self.hands, self.slices)}

    @property
    def unwrapped(self) -> "GraspEnv":
        return self

    def seconds_per_step(self) -> float:
        return self.scene.control_dt

    def __repr__(self) -> str:
        shares = ", ".join(f"{h.name}:{sl.stop - sl.start}" for h, sl in zip(self.hands, self.slices))
        objects = ",".join(self.cfg.objects)
        return f"GraspEnv({self.num_envs} envs [{shares}], objects={objects}, device={self.device})"

    @property
    def student_cloud_slice(self) -> slice:
        """Where the flattened point cloud (``num_points x 3``) sits in the ``student`` observation."""
        start = NUM_ARM + 3 * (1 + NUM_OBS_TIPS)
        return slice(start, start + 3 * self.cfg.num_points)

    @property
    def envs_per_object(self) -> dict[str, torch.Tensor]:
        """Object name -> indices of the envs holding it."""
        return {o: (self.object_index == i).nonzero().flatten() for i, o in enumerate(self.cfg.objects)}


def episodes_needed(episodes_per_hand: int, envs: int) -> int:
    return math.ceil(episodes_per_hand / envs)
