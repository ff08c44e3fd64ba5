"""The cross-embodiment grasp-and-lift environment on MuJoCo Warp (rsl-rl ``VecEnv``).

``num_envs`` envs are split over ``cfg.hands`` in contiguous blocks; each hand is one MuJoCo Warp model with its
own worlds (:class:`HandGroup`). Everything is a torch tensor on ``cfg.device``. The env orchestrates; each part
lives in its own module:

* :mod:`~crossdex.envs.actions` (:class:`ActionMap`): actions -> smoothed joint targets -> ``ctrl``;
* :mod:`~crossdex.envs.world_state`: poses and distances of every world, the arm base frame;
* :mod:`~crossdex.envs.rewards` and :mod:`~crossdex.envs.termination`: reward terms, success rules, explosions;
* :mod:`~crossdex.envs.resets` (:class:`Resets`): starts and their randomization;
* :mod:`~crossdex.envs.observations`: the observation groups and their layout.

Step order (``step``):
1. clip actions to [-1, 1]; the action map writes every hand's targets to ``ctrl``;
2. ``substeps`` physics steps per hand, then kinematics, so poses below match the new ``qpos``;
3. reward terms, success counter, terminations (success, object fell) and time-outs;
4. worlds with non-finite or exploding state are reset and counted (``extras["log"]["Env/exploded"]``); worlds
   whose contact or constraint buffers ran full are counted too (``Env/buffer_overflow``, :class:`BufferMonitor`);
5. finished envs are reset (state written, kinematics recomputed), then observations are built: the returned
   observations of a finished env are its first of the next episode.

A step makes no host sync apart from the episode statistics every ``log_every`` steps (:class:`EpisodeStats`):
resets are computed for every world and written where an env is done (``torch.where``), so on the GPU the CPU
keeps queueing kernels ahead of the device (``tools/count_step_ops.py`` counts ops and syncs), and
``scene.step_graph`` can capture the whole step as one CUDA graph (:mod:`crossdex.sim.step_graph`).
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from contextlib import contextmanager

import torch
from tensordict import TensorDict

try:  # rsl-rl's contract; the env works without rsl-rl installed too
    from rsl_rl.env import VecEnv
except ImportError:  # pragma: no cover
    VecEnv = object  # type: ignore[misc,assignment]

from crossdex.envs.actions import ActionMap, require_retarget_nets
from crossdex.envs.buffer_monitor import BufferMonitor
from crossdex.envs.config import GraspEnvCfg
from crossdex.envs.episode_stats import EpisodeStats
from crossdex.envs.hand_group import NUM_ARM, HandGroup
from crossdex.envs.observations import ObservationLayout, Observations
from crossdex.envs.resets import Resets
from crossdex.envs.rewards import fall_term, lifted, near_object, reward_terms
from crossdex.envs.termination import SuccessCounter, exploded
from crossdex.envs.world_state import BaseFrame, world_state
from crossdex.errors import ConfigError
from crossdex.hands import load_hand
from crossdex.hands.slots import MAX_HAND_DOF, check_hand_dof, label_slots, one_hot_labels
from crossdex.scene.config import SceneCfg, load_scene_cfg
from crossdex.sim.precompile import setup_together
from crossdex.sim.step_graph import StepGraph

__all__ = ["NUM_ARM", "GraspEnv", "episodes_needed", "split_envs"]

REWARD_TERMS = ("r_dis", "r_height", "r_xy", "r_success", "r_fall")


def split_envs(num_envs: int, parts: int) -> list[int]:
    """Equal shares, the remainder going to the first parts."""
    base, extra = divmod(num_envs, parts)
    return [base + (i < extra) for i in range(parts)]


class GraspEnv(VecEnv):
    def __init__(self, cfg: GraspEnvCfg, scene: SceneCfg | None = None):
        self.cfg = cfg
        self.scene = load_scene_cfg() if scene is None else scene
        self.device = dev = torch.device(cfg.device)
        self.num_envs = n = cfg.num_envs
        self.max_episode_length = cfg.episode_length
        self.hands = [load_hand(h) for h in cfg.hands]
        if cfg.action_mode == "eigengrasp":  # every hand without a usable retarget net in one error, before compiling
            require_retarget_nets(cfg.hands, cfg.num_eigengrasps, cfg.retarget_objective, cfg.allow_standin_retarget)
        for h in self.hands:  # the raw joint block has a fixed width, whatever the registry holds
            for term in ["action_mode raw"] * (cfg.action_mode == "raw") + ["obs_hand_dof"] * cfg.obs_hand_dof:
                check_hand_dof(h.name, h.num_dof, term)
        counts = split_envs(n, len(self.hands))
        self.slices = [slice(sum(counts[:i]), sum(counts[: i + 1])) for i in range(len(counts))]
        self.groups = [HandGroup(h, cfg.objects, c, self.scene, cfg.device, cfg.object_scales or (1.0,),
                                 defer_setup=True) for h, c in zip(self.hands, counts)]
        # every hand's kernels compiled together, from scene.compile_workers threads (crossdex.sim.precompile)
        self.compile_report = setup_together([g.sim for g in self.groups], self.scene.compile_workers)
        if self.compile_report is not None and self.compile_report.seconds > 5:  # a first run, not a cached one
            r = self.compile_report
            print(f"[env] {r.modules} kernel modules of {len(self.groups)} hand models compiled together "
                  f"({r.workers} threads): {r.seconds:.0f} s", flush=True)
        # object_index[e]: which of cfg.objects env e holds (every hand's worlds are split over all objects);
        # object_scale[e]: the size of that object (object_scales; 1 without scale randomization)
        self.object_index = torch.cat([g.world_object for g in self.groups]).to(dev)
        self.object_scale = torch.cat([g.world_scale for g in self.groups]).to(dev)
        self.hand_index = torch.cat([torch.full((c,), i, device=dev) for i, c in enumerate(counts)])
        self.embodiment_label = one_hot_labels(label_slots([h.name for h in self.hands],
                                                           [h.label_slot for h in self.hands]), self.hand_index)
        self.gen = torch.Generator(device=dev).manual_seed(cfg.seed)
        if cfg.arm_action == "cartesian" and not all(g.arm_is_hinge for g in self.groups):
            raise ConfigError("arm_action cartesian needs hinge arm joints; the scene's arm has others")

        self.frame = BaseFrame(self.scene.arm_base_pos, self.scene.arm_base_quat, dev)
        self.action_map = ActionMap(cfg, self.groups, self.slices, self.frame.quat_inv, dev)
        self.num_actions = self.action_map.num_actions
        self.actions = torch.zeros(n, self.num_actions, device=dev)  # the last actions (an observation term)
        self.success = SuccessCounter(cfg.success_rule, cfg.success_steps, n, dev)
        self.resets = Resets(cfg, self.groups, self.slices, self.num_actions, self.scene.object_pos, dev)
        self.layout = ObservationLayout.of(cfg, self.num_actions)
        self.observations = Observations(cfg, self.groups, self.slices, self.frame, self.layout, self.object_index,
                                         self.object_scale, self.embodiment_label, self.resets.mount_offset, dev)
        # what other code reads of the parts (the same tensors, updated in place)
        self.targets, self.frozen_targets = self.action_map.targets, self.action_map.frozen_targets
        self.retargeters, self.eigen = self.action_map.retargeters, self.action_map.eigen
        self.lift_count, self.holding = self.success.lift_count, self.success.holding
        self.mount_offset, self.object_xy0 = self.resets.mount_offset, self.resets.object_xy0
        self.mass_scale, self.start_states = self.resets.mass_scale, self.resets.start_states

        self.episode_length_buf = torch.zeros(n, dtype=torch.long, device=dev)
        self.episode_sums = {k: torch.zeros(n, device=dev) for k in REWARD_TERMS}
        self.episode_stats = EpisodeStats([h.name for h in self.hands], self.hand_index, list(self.episode_sums),
                                          cfg.log_every)
        self.common_step = 0
        self.buffers = BufferMonitor(self.groups)
        self.reset(torch.arange(n, device=dev))
        self._obs = self._observe()
        # scene.step_graph: every step after a few eager ones replays one CUDA graph (crossdex.sim.step_graph)
        self.step_graph = (StepGraph([g.sim for g in self.groups], self.gen, replace_generator=self._set_generator)
                           if self.scene.step_graph else None)

    def _set_generator(self, gen: torch.Generator) -> None:
        self.gen = gen

    # ----------------------------------------------------------------------------------------- settings
    @property
    def success_rule(self) -> str:
        """The success rule in force (evaluations set it, :mod:`crossdex.rl.evaluate`)."""
        return self.success.rule

    @success_rule.setter
    def success_rule(self, rule: str) -> None:
        self.success.rule = rule

    @property
    def success_steps(self) -> int:
        return self.success.steps

    @success_steps.setter
    def success_steps(self, steps: int) -> None:
        self.success.steps = steps

    @property
    def start_state_fraction(self) -> float:
        """The share of resets that start from a captured grasp (cfg.start_state_fraction; evaluations set 0)."""
        return self.resets.start_state_fraction

    @start_state_fraction.setter
    def start_state_fraction(self, fraction: float) -> None:
        self.resets.start_state_fraction = fraction

    # ----------------------------------------------------------------------------------------- state
    def state(self) -> dict[str, torch.Tensor]:
        """World-frame quantities of every env, concatenated over hands (:func:`world_state`)."""
        return world_state(self.groups, self.cfg.reward.object_point, MAX_HAND_DOF)

    def _observe(self, resample: bool | None = None) -> TensorDict:
        """The observation groups now; ``resample``: draw the point cloud's points anew (default: if it is time)."""
        resample = self.observations.resample_due(self.common_step) if resample is None else resample
        return self.observations.build(self.state(), self.actions, resample, self.gen)

    def get_observations(self) -> TensorDict:
        return self._obs

    def get_observations_after_reset(self) -> TensorDict:
        """Rebuild the observations after a direct :meth:`reset` call (``step`` does this itself)."""
        self._obs = self._observe()
        return self._obs

    @property
    def student_cloud_slice(self) -> slice:
        """Where the flattened point cloud (``num_points x 3``) sits in the ``student`` observation."""
        return self.layout.slice("student", "cloud")

    # ----------------------------------------------------------------------------------------- actions
    def hand_targets(self, i: int, a_hand: torch.Tensor) -> torch.Tensor:
        """Joint targets of hand group ``i``'s actuated joints for normalised hand actions ``a_hand``, unsmoothed."""
        return self.action_map.hand_targets(i, a_hand)

    def hand_joint_targets(self, i: int, a_hand: torch.Tensor) -> torch.Tensor:
        """Every hand joint's position (coupled ones included) that hand group ``i``'s hand actions ask for."""
        return self.action_map.hand_joint_targets(i, a_hand)

    def palm_jacobians(self) -> torch.Tensor:
        """(num_envs, 6, 6) Jacobians of every env's palm twist (linear; angular, arm base frame) over its arm
        joints, at the current state (what ``arm_action: cartesian`` inverts)."""
        return torch.cat([self.action_map.palm_jacobian(g) for g in self.groups])

    def arm_actions_for(self, arm_targets: torch.Tensor) -> torch.Tensor:
        """The normalised arm actions that drive every env's arm targets towards ``arm_targets``
        (:meth:`ActionMap.arm_actions_for`; scripted controllers)."""
        return self.action_map.arm_actions_for(arm_targets)

    # ----------------------------------------------------------------------------------------- step
    def step(self, actions: torch.Tensor) -> tuple[TensorDict, torch.Tensor, torch.Tensor, dict]:
        # Buffers are updated in place: rsl-rl steps under torch.inference_mode, resets may happen outside it (and
        # scene.step_graph replays a graph that refers to them by address).
        self.actions.copy_(actions.to(self.device, torch.float32).clamp(-1.0, 1.0))
        self.common_step += 1
        resample = self.observations.resample_due(self.common_step)
        with torch.no_grad():
            if self.step_graph is None:
                obs, reward, done, extras = self._step_on_device(resample)
            else:  # the Python-level choices of the step are part of its graph's key
                key = (resample, self.success_rule, self.success_steps, self.start_state_fraction,
                       self.resets.start_key)
                obs, reward, done, extras = self.step_graph.run(key, lambda: self._step_on_device(resample))
        extras["log"].update(self.episode_stats.take(self.common_step))  # a host sync every log_every steps
        self._obs = obs
        return obs, reward, done, extras

    def apply_actions(self) -> None:
        """Write the targets of :attr:`actions` to every hand's ``ctrl`` (envs in a forced-lift hold keep theirs)."""
        self.action_map.apply(self.actions, self.holding if self.success.holds else None)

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
        self.apply_actions()
        self.step_physics()
        buffer_log = self.buffers.update()
        self.episode_length_buf += 1
        s = self.state()
        height = s["height"]
        xy_dist = (s["object_pos"][:, :2] - self.object_xy0).norm(dim=-1)
        lift = lifted(height, s["tip_dist"], s["palm_dist"], xy_dist, self.cfg.reward)
        near = near_object(s["tip_dist"], s["palm_dist"], self.cfg.reward)
        success, hold_over, hold_start = self.success.update(lift, near)
        if hold_start is not None:
            self.action_map.freeze_where(hold_start)
        terms = reward_terms(s["tip_dist"], s["palm_dist"], height, xy_dist, success, self.cfg.reward)
        fell = height < self.cfg.fall_height
        terms["r_fall"] = fall_term(fell, self.cfg.reward)
        reward = sum(terms.values())
        time_out = self.episode_length_buf >= self.max_episode_length
        blown = exploded(self.groups, self.cfg.max_joint_velocity)
        reward = torch.where(blown, torch.zeros_like(reward), torch.nan_to_num(reward))
        terminated = success | hold_over | fell | blown
        done = terminated | time_out
        for k, v in terms.items():
            self.episode_sums[k].add_(torch.nan_to_num(v))
        fell = fell & ~blown
        self.episode_stats.add(done, success, fell, self.episode_length_buf, self.episode_sums)
        log = {f"Reward/{k}": v.mean() for k, v in terms.items()}
        log["Env/exploded"] = blown.float().sum()
        extras = {"time_outs": time_out & ~terminated, "log": {**log, **buffer_log}, "success": success,
                  "fell": fell}
        self.reset_where(done)
        return self._observe(resample), reward, done, extras

    # ----------------------------------------------------------------------------------------- reset
    def reset(self, env_ids: torch.Tensor) -> None:
        """Reset the given envs (global indices); other envs are left untouched."""
        mask = torch.zeros(self.num_envs, dtype=torch.bool, device=self.device)
        self.reset_where(mask.index_fill_(0, env_ids.to(self.device), True))

    def reset_where(self, mask: torch.Tensor) -> None:
        """Reset the envs where ``mask`` is true (:meth:`Resets.write`; the same ops whatever the mask)."""
        self.resets.write(mask, self.gen, self.targets, self.actions)
        self.episode_length_buf.masked_fill_(mask, 0)
        self.success.clear(mask)
        for v in self.episode_sums.values():
            v.masked_fill_(mask, 0.0)

    @contextmanager
    def start_distribution(self, settings: dict[str, object]) -> Iterator["GraspEnv"]:
        """Inside, resets draw the arm and hand from ``settings`` (keys of
        :data:`crossdex.envs.config.START_KEYS`, e.g. a named start of cfg/starts.yaml) instead of the env's own;
        an empty mapping changes nothing."""
        with self.resets.start_distribution(settings) as cfg:
            saved, self.cfg = self.cfg, cfg
            try:
                yield self
            finally:
                self.cfg = saved

    @contextmanager
    def rest_pose_starts(self) -> Iterator["GraspEnv"]:
        """Inside, every reset starts from the rest pose whatever ``start_state_fraction`` (evaluations, recordings)."""
        with self.resets.rest_pose_starts():
            yield self

    # ----------------------------------------------------------------------------------------- misc
    def close(self) -> None:
        """Let go of every hand's model and worlds (the parts hold them too), so their memory can be freed."""
        for part in (self, self.action_map, self.resets, self.observations, self.buffers):
            part.groups.clear()

    @property
    def envs_per_hand(self) -> dict[str, slice]:
        return {h.name: sl for h, sl in zip(self.hands, self.slices)}

    @property
    def envs_per_object(self) -> dict[str, torch.Tensor]:
        """Object name -> indices of the envs holding it."""
        return {o: (self.object_index == i).nonzero().flatten() for i, o in enumerate(self.cfg.objects)}

    @property
    def unwrapped(self) -> "GraspEnv":
        return self

    def seconds_per_step(self) -> float:
        return self.scene.control_dt

    def __repr__(self) -> str:
        shares = ", ".join(f"{h.name}:{sl.stop - sl.start}" for h, sl in zip(self.hands, self.slices))
        objects = ",".join(self.cfg.objects)
        return f"GraspEnv({self.num_envs} envs [{shares}], objects={objects}, device={self.device})"


def episodes_needed(episodes_per_hand: int, envs: int) -> int:
    return math.ceil(episodes_per_hand / envs)
