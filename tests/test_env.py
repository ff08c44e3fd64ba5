"""The grasp environment on device "cpu" with 16 envs over the four training hands."""

from __future__ import annotations

import dataclasses
import functools

import mujoco
import numpy as np
import pytest
import torch

from crossdex.envs import GraspEnv, load_env_cfg
from crossdex.envs.rewards import RewardCfg, lifted, reward_terms
from crossdex.errors import ConfigError
from crossdex.scene.config import load_scene_cfg

NUM_ENVS = 16


def make_env(**overrides) -> GraspEnv:
    base = dict(num_envs=NUM_ENVS, objects=["box"], allow_standin_retarget=True, device="cpu")
    base.update(overrides)
    return GraspEnv(load_env_cfg(**base))


@functools.cache
def shared_env() -> GraspEnv:
    return make_env(student_obs=True)


def random_actions(env: GraspEnv, seed: int, steps: int) -> list[torch.Tensor]:
    g = torch.Generator().manual_seed(seed)
    return [torch.rand(env.num_envs, env.num_actions, generator=g) * 2 - 1 for _ in range(steps)]


def test_shapes_dtypes_and_finite_values():
    env = shared_env()
    assert env.num_actions == 6 + 9
    obs = env.get_observations()
    assert obs["policy"].shape == (NUM_ENVS, 6 + 15 + 7 + env.num_actions)
    assert obs["student"].shape == (NUM_ENVS, 6 + 15 + 512 * 3 + env.num_actions)
    for a in random_actions(env, 0, 5):
        obs, rew, done, extras = env.step(a)
        for group in obs.values():
            assert group.dtype == torch.float32 and torch.isfinite(group).all()
            assert group.abs().max() <= env.cfg.obs_clip
        assert rew.shape == (NUM_ENVS,) and torch.isfinite(rew).all()
        assert done.shape == (NUM_ENVS,) and extras["time_outs"].shape == (NUM_ENVS,)
    assert {"Reward/r_dis", "Reward/r_height", "Reward/r_xy", "Reward/r_success"} <= set(extras["log"])


def _base_frame(env: GraspEnv) -> tuple[np.ndarray, np.ndarray]:
    g = env.groups[0]
    d = mujoco.MjData(g.mjm)
    mujoco.mj_kinematics(g.mjm, d)
    base = int(g.mjm.body("arm_link1").parentid[0])
    return d.xmat[base].reshape(3, 3), d.xpos[base]


def test_palm_observation_is_palm_site_in_arm_base_frame():
    env = shared_env()
    rot, origin = _base_frame(env)
    obs = env.get_observations()["policy"]
    for i, g in enumerate(env.groups):
        site = g.site_xpos[:, g.palm_site].numpy()
        expected = (site - origin) @ rot
        np.testing.assert_allclose(obs[env.slices[i], 6:9].numpy(), expected, atol=1e-5)


def _rotate(quat_wxyz: np.ndarray, v: np.ndarray) -> np.ndarray:
    out = np.zeros(3)
    mujoco.mju_rotVecQuat(out, np.asarray(v, dtype=np.float64), np.asarray(quat_wxyz, dtype=np.float64))
    return out


def test_reward_matches_numpy_reference():
    env = shared_env()
    obs, rew, done, _ = env.step(torch.zeros(NUM_ENVS, env.num_actions))
    # Recompute from the simulator state of the step (envs that were reset would differ: exclude them).
    keep = ~done
    cfg = RewardCfg()
    tip, palm, h, xy = [], [], [], []
    for i, g in enumerate(env.groups):
        sites = g.site_xpos.numpy()
        # The reference point is the object's centre of mass (reward.object_point: com), recomputed here from
        # the body pose and the model's local centre of mass.
        base, quat = g.xpos[:, g.obj_body].numpy(), g.xquat[:, g.obj_body].numpy()
        com_local = g.mjm.body_ipos[g.obj_body]
        obj = np.stack([base[e] + _rotate(quat[e], com_local) for e in range(len(base))])
        tips = sites[:, [g.mjm.site(s).id for s in g.info.tip_sites]]
        tip.append(np.linalg.norm(tips - obj[:, None], axis=-1).mean(-1))
        palm.append(np.linalg.norm(sites[:, g.palm_site] - obj, axis=-1))
        h.append(obj[:, 2] - com_local[2])
        xy.append(np.linalg.norm(base[:, :2] - env.object_xy0[env.slices[i]].numpy(), axis=-1))
    tip, palm, h, xy = map(np.concatenate, (tip, palm, h, xy))
    near = (tip < cfg.tip_near) | (palm < cfg.palm_near)
    err = np.abs(h - cfg.goal_height)
    r_height = np.where(near, 0.9 - 2 * err + (h - cfg.goal_height) + 1 / (err + 1), 0.0)
    clip = cfg.distance_clip
    expected = -2 * np.minimum(tip, clip) - np.minimum(palm, clip) + r_height - 0.3 * xy
    np.testing.assert_allclose(rew.numpy()[keep.numpy()], expected[keep.numpy()], rtol=1e-5, atol=1e-5)


@pytest.mark.parametrize("lift_bonus", ["near", "at_goal"])
def test_lift_bonus_known_values(lift_bonus):
    """r_height with the hand near: on the table (H 0.3), halfway (0.45) and at the goal (0.6); "at_goal" pays the
    1/(|H-0.6|+1) term only within 5 cm of the goal (the official code), so resting at the object earns 0."""
    h = torch.tensor([0.3, 0.45, 0.6, 0.3])
    tip, palm = torch.tensor([0.05, 0.05, 0.05, 0.3]), torch.tensor([0.1, 0.1, 0.1, 0.4])  # the last one is far
    zeros = torch.zeros(4)
    r = reward_terms(tip, palm, h, zeros, zeros.bool(), RewardCfg(lift_bonus=lift_bonus))["r_height"]
    near = [0.9 - 0.6 - 0.3 + 1 / 1.3, 0.9 - 0.3 - 0.15 + 1 / 1.15, 1.9, 0.0]
    at_goal = [0.0, 0.9 - 0.3 - 0.15, 1.9, 0.0]
    np.testing.assert_allclose(r.numpy(), near if lift_bonus == "near" else at_goal, atol=1e-6)
    with pytest.raises(ConfigError, match="reward.lift_bonus 'always' is not one of near, at_goal"):
        load_env_cfg(reward={"lift_bonus": "always"})


def test_max_horizontal_offset_zeroes_lift_terms_far_from_start():
    """With the official 0.4 m limit an object lifted to the goal but pushed 0.5 m away earns no r_height and does
    not count as lifted; without the limit (default) it does."""
    h, tip, palm = torch.full((2,), 0.6), torch.full((2,), 0.05), torch.full((2,), 0.1)
    xy, no_success = torch.tensor([0.1, 0.5]), torch.zeros(2, dtype=torch.bool)
    limited, free = RewardCfg(max_horizontal_offset=0.4), RewardCfg()
    np.testing.assert_allclose(reward_terms(tip, palm, h, xy, no_success, limited)["r_height"].numpy(), [1.9, 0.0])
    np.testing.assert_allclose(reward_terms(tip, palm, h, xy, no_success, free)["r_height"].numpy(), [1.9, 1.9])
    assert lifted(h, tip, palm, xy, limited).tolist() == [True, False]
    assert lifted(h, tip, palm, xy, free).tolist() == [True, True]
    with pytest.raises(ConfigError, match="reward.max_horizontal_offset -0.1 must be > 0"):
        load_env_cfg(reward={"max_horizontal_offset": -0.1})


def _hold_object_below_palm(env: GraspEnv, drop: float) -> float:
    """Zero gravity, arm still, object parked under every palm at one common height; returns that height."""
    height = min(float(g.site_xpos[:, g.palm_site, 2].min()) for g in env.groups) - drop
    for g in env.groups:
        g.sim.view(g.sim.model.opt.gravity)[:] = 0.0
        g.qpos[:, g.obj_qadr:g.obj_qadr + 2] = g.site_xpos[:, g.palm_site, :2]
        g.qpos[:, g.obj_qadr + 2] = height
        g.qvel[:] = 0.0
        g.sim.kinematics()
    return height


def test_success_fires_exactly_after_n_held_steps():
    n = 5
    env = make_env(reset_arm_noise=0.0, mount_noise_std=0.0, success_steps=n)
    height = _hold_object_below_palm(env, drop=0.1)
    env.cfg = dataclasses.replace(env.cfg, reward=RewardCfg(goal_height=height))
    zero = torch.zeros(NUM_ENVS, env.num_actions)
    zero[:, 6:] = -1.0  # hand open (eigengrasp minimum), arm targets at zero
    for step in range(1, n + 1):
        _, rew, done, extras = env.step(zero)
        if step < n:
            assert not done.any(), f"terminated early at step {step}"
            assert (rew < 100).all()
    assert done.all() and extras["success"].all()
    assert (rew > 150).all()  # the +200 success bonus


@pytest.mark.parametrize("rule", ["consecutive", "cumulative"])
def test_a_step_off_the_band_restarts_only_a_consecutive_count(rule):
    n = 4
    env = make_env(reset_arm_noise=0.0, mount_noise_std=0.0, success_steps=n, success_rule=rule)
    height = _hold_object_below_palm(env, drop=0.1)
    in_band = dataclasses.replace(env.cfg, reward=RewardCfg(goal_height=height))
    off_band = dataclasses.replace(env.cfg, reward=RewardCfg(goal_height=height + 0.2))
    zero = torch.zeros(NUM_ENVS, env.num_actions)
    zero[:, 6:] = -1.0
    for band in [in_band] * 2 + [off_band] + [in_band] * 2:  # 4 lifted steps in all, at most 2 in a row
        env.cfg = band
        _, _, done, extras = env.step(zero)
    if rule == "cumulative":
        assert done.all() and extras["success"].all()
    else:
        assert not done.any() and (env.lift_count == 2).all()


def test_forced_lift_freezes_the_targets_and_scores_the_hand_at_the_end_of_the_hold():
    n = 4
    env = make_env(reset_arm_noise=0.0, mount_noise_std=0.0, success_steps=n, success_rule="forced_lift")
    height = _hold_object_below_palm(env, drop=0.1)
    env.cfg = dataclasses.replace(env.cfg, reward=RewardCfg(goal_height=height))
    hold = torch.zeros(NUM_ENVS, env.num_actions)
    hold[:, 6:] = -1.0
    _, _, done, _ = env.step(hold)  # the first lifted step starts the hold
    assert env.holding.all() and not done.any()
    for g, frozen in zip(env.groups, env.frozen_targets):  # the arm where it is, the hand where it was driven
        torch.testing.assert_close(frozen[:, :6], g.qpos[:, g.arm_qadr])
    frozen = [t.clone() for t in env.frozen_targets]
    away = env.slices[0].start  # this env's object is moved out of reach during the hold
    g0 = env.groups[0]
    g0.qpos[0, g0.obj_qadr] += 1.0
    g0.sim.kinematics()
    wild = torch.ones(NUM_ENVS, env.num_actions)  # what the policy asks no longer reaches the targets
    for step in range(1, n + 1):
        _, _, done, extras = env.step(wild)
        if step < n:
            assert not done.any(), f"the hold ended early at step {step}"
            assert all(torch.equal(t, f) for t, f in zip(env.targets, frozen))
    assert done.all()
    expected = torch.ones(NUM_ENVS, dtype=torch.bool)
    expected[away] = False
    assert torch.equal(extras["success"], expected) and not extras["time_outs"].any()


def test_falling_object_terminates():
    env = make_env(log_every=1)  # the episode statistics of every step
    for g in env.groups:
        g.qpos[0, g.obj_qadr + 2] = 0.05  # below the table top: off the table
        g.sim.kinematics()
    _, _, done, extras = env.step(torch.zeros(NUM_ENVS, env.num_actions))
    firsts = [sl.start for sl in env.slices]
    assert done[firsts].all() and not extras["time_outs"][firsts].any()
    assert torch.equal(extras["fell"], done), "exactly the dropped objects count as falls"
    for h in env.hands:  # one of the envs that ended per hand, and only that one, fell
        assert float(extras["log"][f"Fall/{h.name}"]) == 1.0


def test_rollout_falls_reports_the_step_the_displacement_and_the_hand():
    from crossdex.rl.evaluate import rollout_falls

    env = make_env()
    calls = [0]

    def policy(obs):  # on step 3 the first world of every hand gets its object moved 0.7 m along +x, on step 4
        calls[0] += 1  # it is dropped below the table top
        for g in env.groups:
            if calls[0] == 3:
                g.qpos[0, g.obj_qadr] += 0.7
            if calls[0] == 4:
                g.qpos[0, g.obj_qadr + 2] = 0.05
            g.sim.kinematics()
        return torch.zeros(env.num_envs, env.num_actions)

    falls, ended = rollout_falls(env, policy, steps=5)
    assert sorted(f.hand for f in falls) == sorted(h.name for h in env.hands)
    for f in falls:
        assert f.step == 4 and f.displacement[0] == pytest.approx(0.7, abs=0.01)
        assert abs(f.displacement[1]) < 0.01 and 0.25 < f.highest_height < 0.35  # never lifted: about 0.3
    assert ended == {h.name: 1 for h in env.hands}


def test_fall_penalty_is_charged_on_the_falling_step_only():
    rewards = []
    for penalty in (0.0, 7.0):
        env = make_env(reward={"fall_penalty": penalty}, seed=5)
        for g in env.groups:
            g.qpos[0, g.obj_qadr + 2] = 0.05  # the first world of every hand: off the table
            g.sim.kinematics()
        _, rew, done, _ = env.step(torch.zeros(NUM_ENVS, env.num_actions))
        rewards.append((rew, done))
    (r0, d0), (r7, d7) = rewards
    assert torch.equal(d0, d7)
    torch.testing.assert_close(r0 - r7, 7.0 * d0.float())


def test_mount_randomization_moves_the_palm_by_the_sampled_offset():
    env = make_env(mount_noise_std=0.02, reset_arm_noise=0.0)
    g = env.groups[1]
    sl = env.slices[1]
    m = g.mjm
    d = mujoco.MjData(m)
    for w in range(g.num_envs):
        offset = env.mount_offset[sl.start + w].numpy()
        assert np.linalg.norm(offset) > 0
        d.qpos[:] = g.qpos[w].numpy()
        mujoco.mj_kinematics(m, d)
        nominal = d.site_xpos[g.palm_site].copy()
        parent = m.body_parentid[g.mount_body]
        moved = nominal + d.xmat[parent].reshape(3, 3) @ offset
        np.testing.assert_allclose(g.site_xpos[w, g.palm_site].numpy(), moved, atol=1e-5)


def test_reset_touches_only_the_chosen_envs():
    env = make_env()
    for a in random_actions(env, 1, 3):
        env.step(a)
    before = [g.qpos.clone() for g in env.groups]
    chosen = torch.tensor([0, 5])
    env.reset(chosen)
    changed = torch.zeros(NUM_ENVS, dtype=torch.bool)
    for i, g in enumerate(env.groups):
        changed[env.slices[i]] = (g.qpos != before[i]).any(-1)
    assert changed[chosen].all() and not changed[~torch.isin(torch.arange(NUM_ENVS), chosen)].any()
    assert (env.episode_length_buf[chosen] == 0).all()


@pytest.mark.parametrize("unit", ["rad", "range"])
def test_reset_arm_noise_bounds(unit):
    """rad: every arm joint within +-0.2 rad of zero; range: within 0.2 x [lower, upper] of its limits, which for
    the RM65's wider joints (the wrist's +-6.28 rad) reaches well beyond 0.2 rad."""
    env = make_env(reset_arm_noise=0.2, reset_arm_noise_unit=unit)
    for g in env.groups:
        q = g.qpos[:, g.arm_qadr]
        lo, hi = (-0.2, 0.2) if unit == "rad" else (0.2 * g.arm_lo, 0.2 * g.arm_hi)
        assert (q >= lo - 1e-6).all() and (q <= hi + 1e-6).all()
    q = torch.cat([g.qpos[:, g.arm_qadr] for g in env.groups])
    assert (q.abs().max() > 0.3) == (unit == "range")


def test_reset_hand_noise_draws_within_a_fraction_of_the_limits():
    """reset_hand_noise 0.2: each hand joint starts within rest + 0.2 x ([lower, upper] - rest) (rest 0 inside the
    limits), spread over that band, coupled joints follow their drivers, and the hand targets are the start pose."""
    env = make_env(reset_hand_noise=0.2)
    for i, g in enumerate(env.groups):
        q, rest = g.qpos[:, g.hand_qadr], env.resets.rest_hand_q[i]
        index = {name: j for j, name in enumerate(g.info.hand_joints)}
        free = [j for j, name in enumerate(g.info.hand_joints) if name not in {c.joint for c in g.hand.coupled_joints}]
        lo, hi = (rest + 0.2 * (g.hand_lo - rest))[free], (rest + 0.2 * (g.hand_hi - rest))[free]
        assert (q[:, free] >= lo - 1e-6).all() and (q[:, free] <= hi + 1e-6).all()
        assert torch.allclose(env.targets[i][:, 6:], q[:, g.driven_idx])
        for c in g.hand.coupled_joints:
            follow = (c.multiplier * q[:, index[c.driver]] + c.offset).clamp(g.hand_lo[index[c.joint]],
                                                                             g.hand_hi[index[c.joint]])
            assert torch.allclose(q[:, index[c.joint]], follow, atol=1e-6)
    spread = torch.cat([(g.qpos[:, g.hand_qadr] - env.resets.rest_hand_q[i]).abs().max(0).values
                        for i, g in enumerate(env.groups)])
    assert spread.max() > 0.05
    quiet = make_env()
    for i, g in enumerate(quiet.groups):
        assert torch.allclose(g.qpos[:, g.hand_qadr], quiet.resets.rest_hand_q[i].expand(g.num_envs, -1))


def test_start_distribution_switches_resets_and_restores():
    """The official start (cfg/starts.yaml) inside ``start_distribution``: the arm around zero with 0.2 x its range,
    the hand noisy; outside, the env's own bent-elbow start again; an unknown key is a one-line error."""
    from crossdex.envs.config import start_settings

    rest = (0.0, 0.0, 0.8, 0.0, 0.0, 0.0)
    env = make_env(arm_rest_pose=rest)
    every = torch.arange(NUM_ENVS)
    with env.start_distribution(start_settings("official")):
        env.reset(every)
        for g in env.groups:
            q = g.qpos[:, g.arm_qadr]
            assert (q >= 0.2 * g.arm_lo - 1e-6).all() and (q <= 0.2 * g.arm_hi + 1e-6).all()
        assert any((g.qpos[:, g.hand_qadr] != env.resets.rest_hand_q[i]).any() for i, g in enumerate(env.groups))
    env.reset(every)
    for i, g in enumerate(env.groups):
        assert ((g.qpos[:, g.arm_qadr] - torch.tensor(rest)).abs() <= 0.2 + 1e-6).all()
        assert torch.allclose(g.qpos[:, g.hand_qadr], env.resets.rest_hand_q[i].expand(g.num_envs, -1))
    with pytest.raises(ConfigError, match="not start keys"):
        with env.start_distribution({"seed": 3}):
            pass
    with pytest.raises(ConfigError, match="start 'zero' is not one of own, official"):
        start_settings("zero")


def test_arm_rest_pose_centres_the_reset_noise():
    """The arm starts within +-0.2 rad of ``arm_rest_pose`` (the elbow bent by 0.8 rad here), not of zero; the
    elbow bend lowers the palm."""
    rest = (0.0, 0.0, 0.8, 0.0, 0.0, 0.0)
    bent, straight = make_env(arm_rest_pose=rest), make_env()
    for g, g0 in zip(bent.groups, straight.groups):
        q = g.qpos[:, g.arm_qadr]
        assert ((q - torch.tensor(rest)).abs() <= 0.2 + 1e-6).all()
        assert (q[:, 2] >= 0.6 - 1e-6).all()
        assert g.site_xpos[:, g.palm_site, 2].mean() < g0.site_xpos[:, g0.palm_site, 2].mean() - 0.05


def test_arm_rest_pose_needs_six_finite_angles():
    with pytest.raises(ConfigError, match=r"arm_rest_pose \[0.0, 0.8\] must be 6 finite arm joint angles"):
        load_env_cfg(arm_rest_pose=[0.0, 0.8])
    with pytest.raises(ConfigError, match="arm_rest_pose .* must be 6 finite"):
        load_env_cfg(arm_rest_pose=[0.0, 0.0, float("nan"), 0.0, 0.0, 0.0])


def test_reset_arm_noise_rejects_a_bad_unit_or_fraction():
    with pytest.raises(ConfigError, match="reset_arm_noise_unit 'deg' is not one of rad, range"):
        load_env_cfg(reset_arm_noise_unit="deg")
    with pytest.raises(ConfigError, match="reset_arm_noise 1.5 must be >= 0 and <= 1"):
        load_env_cfg(reset_arm_noise=1.5, reset_arm_noise_unit="range")
    with pytest.raises(ConfigError, match="reset_hand_noise -0.1 must be >= 0 and <= 1"):
        load_env_cfg(reset_hand_noise=-0.1)


def test_same_seed_same_first_50_steps():
    runs = []
    for _ in range(2):
        env = make_env(seed=7)
        runs.append([env.step(a)[0]["policy"].clone() for a in random_actions(env, 3, 50)])
    for a, b in zip(*runs):
        torch.testing.assert_close(a, b)


def test_bad_config_key_is_rejected():
    with pytest.raises(ConfigError, match="unknown key 'num_env'"):
        load_env_cfg(num_env=4)
    with pytest.raises(ConfigError, match="action_mode 'joint'"):
        load_env_cfg(action_mode="joint")
    with pytest.raises(ConfigError, match="object_point 'top'"):
        load_env_cfg(reward={"object_point": "top"})
    with pytest.raises(ConfigError, match="arm_action 'relative' is not one of absolute, delta, cartesian"):
        load_env_cfg(arm_action="relative")
    with pytest.raises(ConfigError, match="arm_delta_scale 0.0 must be > 0"):
        load_env_cfg(arm_delta_scale=0.0)
    with pytest.raises(ConfigError, match=r"arm_linear_scale -0.01 must be > 0 \(m per step"):
        load_env_cfg(arm_linear_scale=-0.01)
    with pytest.raises(ConfigError, match="arm_ik_damping 0.0 must be > 0"):
        load_env_cfg(arm_ik_damping=0.0)
    with pytest.raises(ConfigError, match="log_every 0 must be >= 1"):
        load_env_cfg(log_every=0)
    with pytest.raises(ConfigError, match="success_rule 'total' is not one of consecutive, cumulative, forced_lift"):
        load_env_cfg(success_rule="total")


def assert_zero_holds_the_arm_targets(env: GraspEnv):
    """Step ``env`` once with action 0 and check that the arm targets stayed put; returns a getter of them."""
    arm = lambda: [t[:, :6].clone() for t in env.targets]  # noqa: E731
    before = arm()
    env.step(torch.zeros(env.num_envs, env.num_actions))
    for now, was in zip(arm(), before):
        torch.testing.assert_close(now, was)  # action 0 holds the arm where it is
    return arm


def test_delta_arm_actions_step_the_arm_targets_and_hold_them_at_zero():
    from crossdex.envs.actions import scale_to_limits, unscale_from_limits

    env = make_env(arm_action="delta", arm_delta_scale=0.05)
    arm = assert_zero_holds_the_arm_targets(env)
    a = torch.zeros(env.num_envs, env.num_actions)
    before = arm()
    a[:, 0], a[:, 3] = 1.0, -0.5
    env.step(a)
    step = torch.tensor([0.05, 0.0, 0.0, -0.025, 0.0, 0.0])
    for now, was, g in zip(arm(), before, env.groups):
        torch.testing.assert_close(now, torch.minimum(torch.maximum(was + step, g.arm_lo), g.arm_hi))
    # arm_actions_for drives the targets to a wanted pose within a few clipped steps
    want = torch.cat([unscale_from_limits(t, g.arm_lo, g.arm_hi) for t, g in zip(arm(), env.groups)]) - 0.04
    for _ in range(6):
        a[:, :6] = env.arm_actions_for(want)
        assert a[:, :6].abs().max() <= 1.0
        env.step(a)
    for now, g, sl in zip(arm(), env.groups, env.slices):
        torch.testing.assert_close(now, scale_to_limits(want[sl], g.arm_lo, g.arm_hi), atol=1e-5, rtol=0)
    absolute = make_env()
    torch.testing.assert_close(absolute.arm_actions_for(want), want)


def test_palm_jacobian_is_mujocos_site_jacobian_in_the_base_frame():
    from crossdex.envs.arm_control import joint_step
    from crossdex.utils.math import quat_apply

    env = make_env(arm_action="cartesian", mount_noise_std=0.0)  # the CPU model below has the nominal mount
    for g in env.groups:
        J = env.action_map.palm_jacobian(g)
        m, d = g.mjm, mujoco.MjData(g.mjm)
        d.qpos[:] = g.qpos[0].numpy()
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        jacp, jacr = np.zeros((3, m.nv)), np.zeros((3, m.nv))
        mujoco.mj_jacSite(m, d, jacp, jacr, g.palm_site)
        to_base = lambda cols: quat_apply(env.frame.quat_inv.expand(6, 4),  # noqa: E731
                                          torch.tensor(cols[:, g.arm_dadr.numpy()].T, dtype=torch.float32)).T
        torch.testing.assert_close(J[0], torch.cat([to_base(jacp), to_base(jacr)]), atol=1e-5, rtol=0)
    twist = torch.tensor([[0.0, 0.3, 0.0, 0.0, 0.0, 0.0]])
    dq = joint_step(J[:1], twist, 1e-3, max_step=0.05)
    assert dq.abs().max() == pytest.approx(0.05)  # a big twist is scaled to the largest joint step
    assert torch.cosine_similarity(dq, joint_step(J[:1], twist, 1e-3, max_step=1e3)).item() == pytest.approx(1.0)


def test_cartesian_arm_actions_hold_at_zero_and_move_the_palm_along_the_twist():
    from crossdex.envs.actions import unscale_from_limits
    from crossdex.utils.math import quat_apply

    env = make_env(arm_action="cartesian", arm_linear_scale=0.01)
    arm = assert_zero_holds_the_arm_targets(env)
    a = torch.zeros(env.num_envs, env.num_actions)
    for _ in range(20):  # let the arm settle on its targets
        env.step(a)
    up = quat_apply(env.frame.quat_inv, torch.tensor([0.0, 0.0, 1.0]))  # world up in the base frame
    palm = lambda: env.state()["palm"].clone()  # noqa: E731
    start = palm()
    a[:, :3] = 0.5 * up
    for _ in range(10):  # 10 steps of 5 mm up
        env.step(a)
    a[:] = 0.0
    for _ in range(20):
        env.step(a)
    moved = palm() - start
    assert bool((moved[:, 2] > 0.03).all()), moved[:, 2]
    assert bool((moved[:, :2].norm(dim=-1) < 0.5 * moved[:, 2]).all()), moved
    # arm_actions_for gives the twist of the joint step towards wanted targets, per unit of action
    want = torch.cat([unscale_from_limits(t + 0.001, g.arm_lo, g.arm_hi) for t, g in zip(arm(), env.groups)])
    got = env.arm_actions_for(want)
    J = torch.cat([env.action_map.palm_jacobian(g) for g in env.groups])
    expected = (J @ torch.full((env.num_envs, 6, 1), 0.001)).squeeze(-1) / env.action_map.twist_scale
    torch.testing.assert_close(got, expected.clamp(-1, 1), atol=1e-4, rtol=1e-3)


def test_multi_object_batch_gives_each_env_its_own_object_and_cloud():
    """Two objects x two hands in one batch: worlds split per hand, each env's point cloud is its object's."""
    from crossdex.objects.catalog import mesh_bounds

    objects = ("025_mug", "054_softball")
    env = make_env(num_envs=8, hands=["allegro", "leap"], objects=list(objects), student_obs=True)
    np.testing.assert_array_equal(env.object_index.cpu().numpy(), [0, 0, 1, 1, 0, 0, 1, 1])
    assert {o: ids.tolist() for o, ids in env.envs_per_object.items()} == {objects[0]: [0, 1, 4, 5],
                                                                           objects[1]: [2, 3, 6, 7]}
    for a in random_actions(env, 1, 3):
        obs, rew, _, _ = env.step(a)
        assert torch.isfinite(rew).all()
    n_pose = 6 + 15
    clouds = obs["student"][:, n_pose:n_pose + 512 * 3].reshape(8, 512, 3)
    extents = np.sort((clouds.amax(1) - clouds.amin(1)).numpy(), axis=1)  # base frame axes are permuted
    for e, i in enumerate(env.object_index.tolist()):
        b = mesh_bounds(objects[i])
        np.testing.assert_allclose(extents[e], np.sort(b[1] - b[0]), atol=0.008, err_msg=f"env {e}")


def test_mass_randomization_scales_each_worlds_object_and_its_response_to_a_push():
    """Per-world mass factors in [1, 3]: the same force moves each object by 1 / its mass (zero gravity, no contact)."""
    env = make_env(mass_range=[1.0, 3.0], reset_arm_noise=0.0)
    scale = env.mass_scale.clone()
    assert scale.min() >= 1.0 and scale.max() <= 3.0 and scale.std() > 0.1
    moved = []
    for i, g in enumerate(env.groups):
        mass = g.body_mass[:, g.obj_body]
        torch.testing.assert_close(mass, g.obj_mass0 * scale[env.slices[i]])
        torch.testing.assert_close(g.body_subtreemass[:, g.obj_body], mass)
        g.sim.view(g.sim.model.opt.gravity)[:] = 0.0
        g.qpos[:, g.obj_qadr + 2] += 0.05  # lifted off the table
        g.qvel[:] = 0.0
        g.sim.view(g.sim.data.qfrc_applied)[:, g.obj_dadr] = 0.05  # N along x on the free joint
        g.sim.kinematics()
        x0 = g.qpos[:, g.obj_qadr].clone()
        g.sim.step()
        g.sim.synchronize()
        moved.append((g.qpos[:, g.obj_qadr] - x0) * mass)  # displacement x mass: the same in every world
    moved = torch.cat(moved)
    torch.testing.assert_close(moved, moved.mean().expand_as(moved), rtol=0.02, atol=1e-9)
    with pytest.raises(ConfigError, match="mass_range"):
        load_env_cfg(mass_range=[2.0, 1.0])


def test_object_scale_randomization_sizes_each_worlds_object_its_mass_and_its_cloud():
    """object_scales [0.8, 1.25]: worlds split over the two sizes; collision meshes, inertia and the point cloud
    follow each world's size, and both sizes come to rest on the table."""
    from crossdex.objects.catalog import mesh_bounds

    scales = (0.8, 1.25)
    env = make_env(num_envs=8, hands=["allegro", "leap"], objects=["025_mug"], object_scales=list(scales),
                   student_obs=True)
    expected = torch.tensor([0.8, 0.8, 1.25, 1.25] * 2)
    torch.testing.assert_close(env.object_scale, expected)
    assert env.object_index.tolist() == [0] * 8
    n_pose = 6 + 15
    clouds = env.get_observations()["student"][:, n_pose:n_pose + 512 * 3].reshape(8, 512, 3)
    extents = np.sort((clouds.amax(1) - clouds.amin(1)).numpy(), axis=1)
    b = mesh_bounds("025_mug")
    for e, s in enumerate(expected.tolist()):
        np.testing.assert_allclose(extents[e], np.sort(b[1] - b[0]) * s, atol=0.008, err_msg=f"env {e}")
    ratio = scales[1] / scales[0]
    for g in env.groups:
        m = g.sim.model
        rbound = g.sim.view(m.geom_rbound)[:, g.obj_geoms[0]]
        torch.testing.assert_close(rbound[2] / rbound[0], torch.tensor(ratio), rtol=1e-4, atol=0)
        mass, inertia = g.body_mass[:, g.obj_body], g.body_inertia[:, g.obj_body]
        torch.testing.assert_close(mass[2], mass[0])  # fixed mass (0.1 kg) at every size
        torch.testing.assert_close(inertia[2] / inertia[0], torch.full((3,), ratio**2), rtol=1e-3, atol=0)
        torch.testing.assert_close(g.obj_com_local[2] / g.obj_com_local[0], torch.full((3,), ratio), rtol=1e-3,
                                   atol=1e-6)
        for _ in range(30):  # 0.5 s of physics with the arm holding its start pose
            g.sim.step()
        g.sim.synchronize()
        com_height = g.xipos[:, g.obj_body, 2] - env.scene.table_top
        torch.testing.assert_close(com_height, g.obj_com_local[:, 2], atol=0.004, rtol=0)
    with pytest.raises(ConfigError, match="object scales"):
        load_env_cfg(object_scales=[1.0, -0.5])


def test_buffer_monitor_counts_dropped_contacts_and_reports_peak_usage():
    env = shared_env()
    for a in random_actions(env, 3, 3):
        log = env.step(a)[3]["log"]
        assert float(log["Env/buffer_overflow"]) == 0.0  # the default buffers hold every world's contacts
        assert 0.0 <= float(log["Env/solver_limit"]) <= 1.0
    report = env.buffers.report()
    assert set(report) == {h.name for h in env.hands}
    for usage in report.values():
        # the box rests on the table in every world: several contacts each, well inside the buffers
        assert usage["peak_contacts_per_world"] >= 1.0 and 0 < usage["peak_contacts_of_naconmax"] < 1.0
        assert 0 < usage["peak_constraints_one_world"] <= env.scene.njmax
    tiny = GraspEnv(load_env_cfg(num_envs=4, hands=["allegro"], objects=["box"], allow_standin_retarget=True,
                                 device="cpu"), scene=load_scene_cfg(nconmax=1))
    dropped = sum(float(tiny.step(torch.zeros(4, tiny.num_actions))[3]["log"]["Env/buffer_overflow"])
                  for _ in range(3))
    assert dropped > 0  # one contact per world cannot hold a box on a table: every step reports it
    assert tiny.buffers.report()["allegro"]["peak_contacts_of_naconmax"] > 1.0  # detected, not all kept


def test_an_evaluation_without_numbers_is_refused():
    from crossdex.errors import CrossDexError
    from crossdex.rl.evaluate import check_evaluated

    hands = ["shadow", "allegro", "leap"]
    check_evaluated(hands, {"leap": "no retarget network"}, required=("shadow", "allegro"))  # a test hand may be
    with pytest.raises(CrossDexError, match="evaluation failed for hand 'allegro': no retarget network"):
        check_evaluated(hands, {"allegro": "no retarget network"}, required=("shadow", "allegro"))
    with pytest.raises(CrossDexError, match="evaluation failed for hand 'shadow': unknown key"):
        check_evaluated(hands, {h: "unknown key" for h in hands})


def test_episode_stats_report_means_over_the_ended_episodes_every_log_every_steps():
    from crossdex.envs.episode_stats import EpisodeStats

    stats = EpisodeStats(["a", "b"], torch.tensor([0, 0, 1, 1]), ["r_x"], log_every=2)
    sums = {"r_x": torch.tensor([1.0, 2.0, 3.0, 4.0])}
    no = torch.zeros(4, dtype=torch.bool)
    stats.add(torch.tensor([True, False, False, False]), torch.tensor([True, False, False, False]), no,
              torch.tensor([10, 0, 0, 0]), sums)
    assert stats.take(1) == {}  # not a reporting step: nothing, and nothing is lost
    stats.add(torch.tensor([False, True, False, False]), no, torch.tensor([False, True, False, False]),
              torch.tensor([0, 30, 0, 0]), sums)
    log = stats.take(2)
    assert set(log) == {"Success/a", "Fall/a", "Episode_length/a", "Episode_Reward/r_x"}  # no episode of b ended
    assert (float(log["Success/a"]), float(log["Fall/a"]), float(log["Episode_length/a"])) == (0.5, 0.5, 20.0)
    assert float(log["Episode_Reward/r_x"]) == 1.5  # (1 + 2) / 2
    assert stats.take(4) == {}  # reported sums start over


def test_observation_layout_names_where_every_term_sits():
    env = make_env(student_obs=True, obs_hand_dof=True, obs_embodiment_label=True, obs_mount_offset=True,
                   mount_noise_std=0.01)
    env.step(torch.rand(NUM_ENVS, env.num_actions) * 2 - 1)
    obs, layout = env.get_observations(), env.layout
    for group in ("policy", "student"):
        assert obs[group].shape[1] == layout.width(group)
        assert torch.equal(obs[group][:, layout.slice(group, "actions")], env.actions)
        assert torch.equal(obs[group][:, layout.slice(group, "mount_offset")], env.mount_offset)
        assert torch.equal(obs[group][:, layout.slice(group, "embodiment_label")], env.embodiment_label)
        hand_q = obs[group][:, layout.slice(group, "hand_dof")]
        for sl, g in zip(env.slices, env.groups):
            assert torch.allclose(hand_q[sl, :g.num_dof], g.qpos[:, g.hand_qadr])
            assert (hand_q[sl, g.num_dof:] == 0).all()
    assert env.student_cloud_slice == layout.slice("student", "cloud")
    with pytest.raises(KeyError, match="has no term 'cloud'"):
        layout.slice("policy", "cloud")


def test_close_lets_go_of_every_hand_model():
    import gc
    import weakref

    env = make_env(hands=["allegro"], num_envs=2)
    sim = weakref.ref(env.groups[0].sim)
    env.close()
    gc.collect()
    assert sim() is None, "a part of the closed env still holds a hand model"
