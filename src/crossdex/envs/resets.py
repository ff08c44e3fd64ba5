"""Where an episode starts, and the randomization drawn with it.

A fresh start: the arm around ``arm_rest_pose`` (``reset_arm_noise``, in rad or as a share of each joint's range),
the hand at rest plus ``reset_hand_noise`` x its joint ranges (the official code's ``resetDofPosRandomInterval``),
the object upright at its nominal start shifted by up to ``reset_object_xy_noise`` in x and y, and the hand's mount
offset ~ N(0, ``mount_noise_std``). A share ``start_state_fraction`` of resets starts from a captured grasp of the
world's own object instead (:mod:`crossdex.envs.start_states`). Object friction (``friction_range``) and mass
(``mass_range``) are redrawn too. Every world draws a reset at every call and it is written only where asked, so the
number of ops does not depend on the mask and nothing waits for the device.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from dataclasses import replace

import torch

from crossdex.envs.actions import unscale_from_limits
from crossdex.envs.config import START_KEYS, GraspEnvCfg, start_values
from crossdex.envs.hand_group import NUM_ARM, HandGroup
from crossdex.envs.start_states import ObjectBanks, StartStates, load_start_states
from crossdex.errors import ConfigError


def coupled_hand_pose(g: HandGroup, q: torch.Tensor) -> torch.Tensor:
    """Hand joint positions ``q`` (..., num_dof) with every coupled joint set from its driver, within the limits."""
    q = q.clone()
    index = {name: i for i, name in enumerate(g.info.hand_joints)}
    for c in g.hand.coupled_joints:
        q[..., index[c.joint]] = c.multiplier * q[..., index[c.driver]] + c.offset
    return torch.minimum(torch.maximum(q, g.hand_lo), g.hand_hi)


class Resets:
    """Draws and writes the starts of every hand group's worlds; holds what a start fixes for its episode
    (``mount_offset``, ``object_xy0`` (the object's start xy), ``mass_scale``), each (num_envs, ...)."""

    def __init__(self, cfg: GraspEnvCfg, groups: Sequence[HandGroup], slices: Sequence[slice], num_actions: int,
                 object_start: Sequence[float], device: torch.device):
        self.cfg, self.groups, self.slices = cfg, list(groups), list(slices)
        self.num_actions, self.device = num_actions, device
        n = sum(g.num_envs for g in self.groups)
        self.mount_offset = torch.zeros(n, 3, device=device)
        self.object_xy0 = torch.zeros(n, 2, device=device)
        self.mass_scale = torch.ones(n, device=device)  # the object's sampled mass factor (mass_range)
        self.rest_hand_q = [coupled_hand_pose(g, torch.zeros(g.num_dof, device=device)) for g in self.groups]
        # each group's fresh start before its noise: qpos (qpos0, the hand at rest, the object upright at its
        # nominal start) and the hand's targets
        obj = torch.cat([torch.tensor(object_start, device=device, dtype=torch.float32),
                         torch.tensor([1.0, 0, 0, 0], device=device)])
        self.start_qpos, self.start_hand_targets = [], []
        for g, rest in zip(self.groups, self.rest_hand_q):
            q = torch.tensor(g.mjm.qpos0, dtype=torch.float32, device=device)
            q[g.hand_qadr] = rest
            q[g.obj_qadr:g.obj_qadr + 7] = obj
            self.start_qpos.append(q.expand(g.num_envs, -1).contiguous())
            self.start_hand_targets.append(rest[g.driven_idx].expand(g.num_envs, -1).contiguous())
        self.arm_rest = torch.tensor(cfg.arm_rest_pose, dtype=torch.float32, device=device)
        self.start_key = start_values(cfg, {})  # the start distribution in force (part of a step graph's key)
        # start_states[i]: the banks of group i's hand on every one of cfg.objects (a world starts from its own
        # object's); start_state_fraction: the share of resets from them (evaluations set it to 0)
        self.start_state_fraction = cfg.start_state_fraction
        self.start_states: list[ObjectBanks] | None = None
        if cfg.start_state_fraction > 0:
            self.start_states = [ObjectBanks.concat([self._bank(obj, g) for obj in cfg.objects])
                                 for g in self.groups]

    def _bank(self, obj: str, g: HandGroup) -> StartStates:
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

    def write(self, mask: torch.Tensor, gen: torch.Generator, targets: Sequence[torch.Tensor],
              actions: torch.Tensor) -> None:
        """Reset the worlds where ``mask``: their state, mount, object friction and mass, and each group's
        ``targets[i]`` and ctrl and the last ``actions`` (zero, or the captured grasp's), drawn from ``gen``; the
        kinematics of every world are recomputed (unchanged ones get the poses they already have)."""
        cfg = self.cfg
        for i, (g, sl) in enumerate(zip(self.groups, self.slices)):
            n, m = g.num_envs, mask[sl]
            mc = m[:, None]
            u = torch.rand(n, NUM_ARM + 3, device=self.device, generator=gen)  # arm, object xy, start state
            qpos = self.start_qpos[i].clone()
            arm = self._arm_q(g, u[:, :NUM_ARM])
            qpos[:, g.arm_qadr] = arm
            xy = qpos[:, g.obj_qadr:g.obj_qadr + 2]
            xy.add_(u[:, NUM_ARM:NUM_ARM + 2], alpha=2 * cfg.reset_object_xy_noise).sub_(cfg.reset_object_xy_noise)
            qvel = torch.zeros_like(g.qvel)
            offset = torch.randn(n, 3, device=self.device, generator=gen) * cfg.mount_noise_std
            hand_targets = self.start_hand_targets[i]
            if cfg.reset_hand_noise > 0.0:
                hand = self._hand_q(i, g, gen)
                qpos[:, g.hand_qadr] = hand
                hand_targets = hand[:, g.driven_idx]
            start_targets = torch.cat([arm, hand_targets], dim=-1)
            xy0, start_actions = xy, torch.zeros(n, self.num_actions, device=self.device)
            if self.start_states is not None and self.start_state_fraction > 0:
                grasp = m & (u[:, -1] < self.start_state_fraction)
                bank, pick = self.start_states[i].states, self.start_states[i].sample(g.world_object, gen)
                gc = grasp[:, None]
                qpos, qvel = torch.where(gc, bank.qpos[pick], qpos), torch.where(gc, bank.qvel[pick], qvel)
                start_targets = torch.where(gc, bank.targets[pick], start_targets)
                offset = torch.where(gc, bank.mount_offset[pick], offset)
                xy0 = torch.where(gc, bank.object_xy0[pick], xy0)
                grasp_actions = bank.actions[pick].clone()
                if cfg.arm_action != "absolute":  # the bank's arm actions are absolute; a held grasp's step is 0
                    grasp_actions[:, :NUM_ARM].zero_()
                start_actions = torch.where(gc, grasp_actions, start_actions)
            g.qpos.copy_(torch.where(mc, qpos, g.qpos))
            g.qvel.copy_(torch.where(mc, qvel, g.qvel))
            g.qacc_warmstart.masked_fill_(mc, 0.0)
            mount = g.body_pos[:, g.mount_body]
            mount.copy_(torch.where(mc, g.mount_nominal + offset, mount))
            if cfg.friction_range is not None:
                lo, hi = cfg.friction_range
                scale = lo + (hi - lo) * torch.rand(n, 1, device=self.device, generator=gen)
                fr = g.geom_friction[:, g.obj_geoms, 0]
                g.geom_friction[:, g.obj_geoms, 0] = torch.where(mc, g.obj_friction0[:, 0] * scale, fr)
            if cfg.mass_range is not None:
                self._randomize_mass(g, m, self.mass_scale[sl], gen)
            targets[i].copy_(torch.where(mc, start_targets, targets[i]))
            g.ctrl.copy_(torch.where(mc, start_targets, g.ctrl))
            self.mount_offset[sl] = torch.where(mc, offset, self.mount_offset[sl])
            self.object_xy0[sl] = torch.where(mc, xy0, self.object_xy0[sl])
            actions[sl] = torch.where(mc, start_actions, actions[sl])
            g.sim.kinematics()

    def _hand_q(self, i: int, g: HandGroup, gen: torch.Generator) -> torch.Tensor:
        """(n, num_dof) hand starts of group ``i``: the rest pose plus ``reset_hand_noise`` x ([lower, upper] - rest),
        uniform per joint (the official code's ``resetDofPosRandomInterval`` on the hand joints)."""
        rest = self.rest_hand_q[i].expand(g.num_envs, -1)
        u = torch.rand(g.num_envs, g.num_dof, device=self.device, generator=gen)
        noisy = rest + self.cfg.reset_hand_noise * (g.hand_lo - rest + (g.hand_hi - g.hand_lo) * u)
        return coupled_hand_pose(g, noisy)

    def _arm_q(self, g: HandGroup, u: torch.Tensor) -> torch.Tensor:
        """Arm poses around ``arm_rest_pose`` from uniform samples ``u`` (n, 6) in [0, 1): uniform within
        +-``reset_arm_noise`` rad (unit ``rad``), or within ``reset_arm_noise`` x [lower, upper] of each joint's limits
        (unit ``range``: the official code's ``resetDofPosRandomInterval``); clamped to the limits."""
        lo, hi = (g.arm_lo, g.arm_hi) if self.cfg.reset_arm_noise_unit == "range" else (-1.0, 1.0)
        q = self.arm_rest + self.cfg.reset_arm_noise * (lo + (hi - lo) * u)
        return torch.minimum(torch.maximum(q, g.arm_lo), g.arm_hi)

    def _randomize_mass(self, g: HandGroup, m: torch.Tensor, mass_scale: torch.Tensor, gen: torch.Generator) -> None:
        """Where ``m``: scale the object's mass and inertia (same shape, other density) by U(mass_range), and write
        the factors into ``mass_scale`` (the group's rows of :attr:`mass_scale`)."""
        lo, hi = self.cfg.mass_range
        scale = lo + (hi - lo) * torch.rand(g.num_envs, device=self.device, generator=gen)
        scale = torch.where(m, scale, mass_scale)
        mass_scale.copy_(scale)
        mass = g.obj_mass0 * scale
        g.body_mass[:, g.obj_body] = mass
        g.body_inertia[:, g.obj_body] = g.obj_inertia0 * scale[:, None]
        g.body_subtreemass[:, g.obj_body] = mass
        g.body_subtreemass[:, 0] = g.world_subtreemass0 + mass - g.obj_mass0

    @contextmanager
    def start_distribution(self, settings: dict[str, object]) -> Iterator[GraspEnvCfg]:
        """Inside, starts draw the arm and hand from ``settings`` (keys of :data:`START_KEYS`, e.g. a named start of
        cfg/starts.yaml) instead of the configured ones; yields the settings in force as a config."""
        unknown = sorted(set(settings) - set(START_KEYS))
        if unknown:
            raise ConfigError(f"start settings {unknown} are not start keys; valid: {', '.join(START_KEYS)}")
        saved = self.cfg, self.arm_rest, self.start_key
        self.start_key = start_values(self.cfg, settings)
        self.cfg = replace(self.cfg, **dict(zip(START_KEYS, self.start_key)))
        self.arm_rest = torch.tensor(self.cfg.arm_rest_pose, dtype=torch.float32, device=self.device)
        try:
            yield self.cfg
        finally:
            self.cfg, self.arm_rest, self.start_key = saved

    @contextmanager
    def rest_pose_starts(self) -> Iterator[None]:
        """Inside, every start is a fresh one whatever ``start_state_fraction`` (evaluations, recordings)."""
        saved, self.start_state_fraction = self.start_state_fraction, 0.0
        try:
            yield
        finally:
            self.start_state_fraction = saved
