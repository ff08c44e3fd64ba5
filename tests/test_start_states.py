"""Start states from the scripted grasp (``start_state_fraction``): captured, saved, loaded, used only in training."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from conftest import command

from crossdex.envs import GraspEnv, load_env_cfg
from crossdex.envs.start_states import STAGE_NAMES, parse_stages, save_start_states, start_states_path
from crossdex.errors import AssetError, ConfigError
from crossdex.grasps.capture import STAGES, capture_grasp_states, capture_steps
from crossdex.grasps.scripted import GraspScript, side_script
from crossdex.rl import approach_report
from crossdex.rl.train_teacher import latest_checkpoint

teacher, distill, finetune, evaluate, approach = (command(name) for name in ("teacher", "distill", "finetune", "eval",
                                                                              "approach-report"))

HANDS = ["shadow", "allegro"]
SET_BACKS = (0.04, 0.05)


def box_env(num_envs: int, **overrides) -> GraspEnv:
    return GraspEnv(load_env_cfg(num_envs=num_envs, hands=HANDS, objects=["box"], device="cpu",
                                 allow_standin_retarget=True, **overrides))


def set_arm_pose(env: GraspEnv, pose: list[float]) -> None:
    """Every world's arm joints at ``pose`` (rad), kinematics recomputed."""
    for g in env.groups:
        g.qpos[:, g.arm_qadr] = torch.tensor(pose)
        g.sim.kinematics()


@pytest.fixture(scope="module")
def captured(tmp_path_factory) -> tuple:
    cache = tmp_path_factory.mktemp("cache")
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("CROSSDEX_CACHE", str(cache))
        env = box_env(len(SET_BACKS) * len(HANDS))
        states = capture_grasp_states(env, SET_BACKS, GraspScript(), stages=("pregrasp", "grasp"))
        for hand, s in zip(HANDS, states):
            if len(s):
                save_start_states(s, start_states_path("box", hand))
    return cache, states


def test_capture_keeps_open_and_closed_hands_near_the_resting_object(captured):
    _, states = captured
    for s in states:
        assert s.qpos.shape[0] == s.actions.shape[0] == s.mount_offset.shape[0] == len(s)
        assert torch.isfinite(s.qpos).all() and torch.isfinite(s.qvel).all()
        closed, opened = s.actions[:, 6] > 0.9, s.actions[:, 6] < -0.9  # first eigengrasp at its closed / open end
        assert bool((closed | opened).all())
        assert int(closed.sum()) >= 1 and int(opened.sum()) >= 1, (int(closed.sum()), int(opened.sum()))


def test_capture_rejects_unknown_stages():
    with pytest.raises(ValueError, match="choose from reach, approach, pregrasp, grasp"):
        parse_stages("pregrasp,lift")


def test_stages_are_taken_in_the_order_of_the_script():
    steps = {name: stage.step(GraspScript()) for name, stage in STAGES.items()}
    assert steps == {"reach": 30, "approach": 120, "pregrasp": 180, "grasp": 240}
    # the side approach: a quarter into the 300 steps from the rest pose, then the ends of its next three phases
    steps = {name: stage.step(side_script()) for name, stage in STAGES.items()}
    assert steps == {"reach": 75, "approach": 360, "pregrasp": 420, "grasp": 480}
    assert capture_steps(side_script(), ("reach", "pregrasp")) == 421  # the episode outlasts the stage's step


def test_capture_refuses_a_script_longer_than_the_episodes():
    env = box_env(len(SET_BACKS) * len(HANDS))  # 300-step episodes: the side script's grasp comes at step 480
    with pytest.raises(ValueError, match="stage 'grasp' at control step 480, not before the end of the env's "
                                         "300-step episodes: give the env episodes of at least 481 steps"):
        capture_grasp_states(env, SET_BACKS, side_script(), stages=("reach", "grasp"))


def test_episodes_of_capture_steps_keep_the_last_stages_states():
    # the side script's approach ends at step 360: a 360-step episode ends there too, and its state is the next
    # reset's (the bug that kept no side "grasp" state); capture_steps' 361 keeps it
    script = side_script()
    env = box_env(len(SET_BACKS) * len(HANDS), episode_length=capture_steps(script, ("approach",)))
    states = capture_grasp_states(env, SET_BACKS, script, stages=("approach",))
    assert [len(s) for s in states] == [len(SET_BACKS)] * len(HANDS)
    with pytest.raises(ValueError, match="at least 361 steps"):
        capture_grasp_states(box_env(len(SET_BACKS) * len(HANDS), episode_length=360), SET_BACKS, script,
                             stages=("approach",))


def test_reach_and_approach_states_lie_between_the_rest_pose_and_the_object(tmp_path, monkeypatch):
    monkeypatch.setenv("CROSSDEX_CACHE", str(tmp_path))
    env = box_env(len(SET_BACKS) * len(HANDS))
    rest_palm = env.state()["palm_dist"]
    states = capture_grasp_states(env, SET_BACKS, GraspScript(), stages=("reach", "approach"))
    for hand, s in zip(HANDS, states):
        assert len(s) == 2 * len(SET_BACKS)  # no nearness condition: every env's state is kept at both stages
        assert bool((s.actions[:, 6] < -0.9).all())  # the hand is still open
        save_start_states(s, start_states_path("box", hand))
    palm = box_env(16, start_state_fraction=1.0).state()["palm_dist"]
    assert float(palm.max()) < float(rest_palm.min()) - 0.1, (palm, rest_palm)
    assert float(palm.min()) < 0.2 and float(palm.max()) > 0.25, palm  # approach states near, reach states halfway


def test_env_resets_from_captured_states_and_evaluation_starts_at_rest(captured, monkeypatch):
    cache, states = captured
    monkeypatch.setenv("CROSSDEX_CACHE", str(cache))
    env = box_env(8, start_state_fraction=1.0)
    s = env.state()
    for i, g in enumerate(env.groups):
        bank = states[i]
        nearest = torch.cdist(g.qpos, bank.qpos).min(dim=1)
        assert float(nearest.values.max()) == 0.0  # every world holds one captured state exactly
        sl = env.slices[i]
        assert torch.equal(env.actions[sl], bank.actions[nearest.indices])
        assert torch.equal(env.mount_offset[sl], bank.mount_offset[nearest.indices])
        assert (s["palm_dist"][sl] <= env.cfg.reward.palm_near).all()
    assert torch.isfinite(env.get_observations()["policy"]).all()
    with env.rest_pose_starts():
        env.reset(torch.arange(env.num_envs))
        assert (env.state()["palm_dist"] > 0.3).all()  # the arm's rest pose, far above the box
        assert (env.actions == 0).all()
    assert env.start_state_fraction == 1.0


def test_raw_action_and_other_k_envs_start_from_eigengrasp_banks(captured, monkeypatch):
    """The banks hold eigengrasp actions (6 + 9); a raw-action env (MT-Raw-A/OA) observes as last action the hand's
    captured joint targets normalised to its limits, which map back to exactly those targets; k = 3 gets zeros."""
    cache, states = captured
    monkeypatch.setenv("CROSSDEX_CACHE", str(cache))
    env = box_env(8, start_state_fraction=1.0, action_mode="raw")
    assert env.actions.shape == (8, env.num_actions) and env.num_actions > states[0].actions.shape[1]
    for i, g in enumerate(env.groups):
        a = env.actions[env.slices[i]]
        assert float(a.abs().max()) <= 1.0 and bool((a[:, 6 + g.num_dof:] == 0).all())
        torch.testing.assert_close(env.hand_targets(i, a[:, 6:]), env.targets[i][:, 6:], atol=1e-5, rtol=0)
        assert float(a[:, 6:6 + g.num_dof].abs().sum()) > 0
    env = box_env(8, start_state_fraction=1.0, num_eigengrasps=3)
    assert env.actions.shape == (8, 9) and bool((env.actions[:, 6:] == 0).all())
    bank_arm = torch.cat([s.actions[:, :6] for s in states])
    assert bool(torch.isin(env.actions[:, :6], bank_arm).all())


def test_fraction_zero_never_uses_start_states(captured, monkeypatch):
    cache, _ = captured
    monkeypatch.setenv("CROSSDEX_CACHE", str(cache))
    env = box_env(8, start_state_fraction=0.0)
    assert env.start_states is None and (env.state()["palm_dist"] > 0.3).all()


def test_missing_or_mismatched_start_states_are_clear_errors(tmp_path, monkeypatch):
    monkeypatch.setenv("CROSSDEX_CACHE", str(tmp_path))
    hint = "crossdex start-states --object box --hands shadow"
    with pytest.raises(AssetError, match=f"no start states for shadow on box.*{hint}"):
        box_env(4, start_state_fraction=0.5)
    for hand in HANDS:
        path = start_states_path("box", hand)
        arrays = {k: np.zeros((2, 3), np.float32)
                  for k in ("qpos", "qvel", "targets", "actions", "mount_offset", "object_xy0")}
        np.savez(path, stage=np.zeros(2, np.int64), **arrays)
    with pytest.raises(AssetError, match="qpos has shape \\(2, 3\\)"):
        box_env(4, start_state_fraction=0.5)


def test_start_state_stages_choose_the_resets_of_a_mixed_bank(captured, monkeypatch):
    cache, states = captured
    monkeypatch.setenv("CROSSDEX_CACHE", str(cache))
    for stage, closed in (("grasp", True), ("pregrasp", False)):
        env = box_env(8, start_state_fraction=1.0, start_state_stages=[stage])
        for bank in (banks.states for banks in env.start_states):
            assert len(bank) >= 1 and bool((bank.stage == STAGE_NAMES.index(stage)).all())
            assert bool(((bank.actions[:, 6] > 0.9) == closed).all())  # grasp states closed, pregrasp ones open
    with pytest.raises(AssetError, match=r"hold no state of stages \['reach'\] \(they hold \['grasp', 'pregrasp'\]\)"):
        box_env(8, start_state_fraction=1.0, start_state_stages=["reach"])


def test_an_upward_cartesian_twist_lifts_the_box_from_the_captured_grasps(captured, monkeypatch):
    """With ``arm_action: cartesian`` the lift is one constant action: the grasp's hand action and a world-up twist."""
    from crossdex.utils.math import quat_apply

    cache, _ = captured
    monkeypatch.setenv("CROSSDEX_CACHE", str(cache))
    env = box_env(8, start_state_fraction=1.0, start_state_stages=["grasp"], arm_action="cartesian")
    start = env.state()["height"].clone()
    a = env.actions.clone()  # the grasps' own hand actions; arm 0 (hold)
    a[:, :3] = 0.5 * quat_apply(env.frame.quat_inv, torch.tensor([0.0, 0.0, 1.0]))  # 5 mm up per step
    for _ in range(40):
        _, _, done, _ = env.step(a)
        assert not done.any()
    lifted = env.state()["height"] - start
    assert float(lifted.max()) > 0.1, lifted  # the palm rose 0.2 m; the box went with it in some worlds


@pytest.mark.parametrize("overrides, match", [
    ({"start_state_fraction": 1.5}, "start_state_fraction 1.5 must be in"),
    ({"start_state_fraction": 0.5, "objects": ["025_mug"], "object_scales": [0.9, 1.0]},
     "needs objects at their own size"),
    ({"start_state_stages": ["grasp", "lift"]}, "start_state_stages: stages 'grasp,lift': choose from reach"),
])
def test_bad_start_state_settings_are_refused(overrides, match):
    with pytest.raises(ConfigError, match=match):
        load_env_cfg(num_envs=8, hands=HANDS, **overrides)


def test_teacher_trains_with_start_states_and_evaluates_from_either_start(captured, monkeypatch, tmp_path):
    import json

    cache, _ = captured
    monkeypatch.setenv("CROSSDEX_CACHE", str(cache))
    out = teacher(["--object", "box", "--hands", ",".join(HANDS), "--envs", "8", "--device", "cpu",
                   "--iters", "1", "--eval-episodes", "2", "--eval-envs", "2", "--eval-hands", "train",
                   "--allow-standin-retarget", "--no-record", "--run-dir", str(tmp_path / "run"),
                   "--results-dir", str(tmp_path / "res"), "--env", "start_state_fraction=0.5",
                   "episode_length=30"])
    record = json.loads(out["result_path"].read_text())
    assert record["config"]["env_overrides"]["start_state_fraction"] == 0.5
    ckpt = latest_checkpoint(out["run_dir"])
    assert "start_state_fraction" not in torch.load(ckpt, weights_only=True)["infos"]["env"]["env_cfg"]
    res = evaluate(["--ckpt", str(ckpt), "--hands", ",".join(HANDS), "--envs-per-hand", "2", "--episodes", "2",
                    "--device", "cpu", "--allow-standin-retarget", "--from-start-states",
                    "--results-dir", str(tmp_path / "res")])
    saved = json.loads(res["result_path"].read_text())
    assert saved["kind"] == "grasp_start_eval" and saved["config"]["from_start_states"] is True
    assert set(saved["metrics"]["success"]) == set(HANDS)
    banks = saved["config"]["start_state_banks"]
    assert {h: banks[h]["box"]["states"] for h in HANDS} == {h: len(s) for h, s in zip(HANDS, captured[1])}
    assert all(len(banks[h]["box"]["sha256"]) == 16 for h in HANDS)
    # An evaluation in other settings than training's (a bent-elbow rest pose) names them and stays out of tables.
    bent = evaluate(["--ckpt", str(ckpt), "--hands", HANDS[0], "--envs-per-hand", "2", "--episodes", "2",
                     "--device", "cpu", "--allow-standin-retarget", "--env", "arm_rest_pose=[0,0,0.8,0,0,0]",
                     "--results-dir", str(tmp_path / "res")])
    assert json.loads(bent["result_path"].read_text())["config"]["eval_env_overrides"] == {
        "arm_rest_pose": [0, 0, 0.8, 0, 0, 0]}
    with pytest.raises(ConfigError, match="unknown key 'arm_rest'"):
        evaluate(["--ckpt", str(ckpt), "--hands", HANDS[0], "--device", "cpu", "--env", "arm_rest=[0]"])
    with pytest.raises(SystemExit):  # a setting of the evaluation itself: one usage line
        evaluate(["--ckpt", str(ckpt), "--device", "cpu", "--env", "num_envs=4"])
    # The approach report from the captured states: every palm starts near the object, so it was near at once.
    report = approach(["--ckpt", str(ckpt), "--envs-per-hand", "2", "--steps", "6", "--pose-step", "3",
                       "--device", "cpu", "--from-start-states", "--allow-standin-retarget",
                       "--results-dir", str(tmp_path / "res")])
    for hand in HANDS:
        r = report["per_hand"][hand]
        assert r["min_palm_dist"] <= 0.15 and r["near_steps"] >= 1 and r["highest_height"] >= 0.29
        assert r["palm_normal_z_at_pose_step"] < -0.5  # the scripted grasp holds the palm facing down


def test_student_distils_with_start_states_and_is_scored_from_grasps(captured, monkeypatch, tmp_path):
    import json

    cache, states = captured
    monkeypatch.setenv("CROSSDEX_CACHE", str(cache))
    common = ["--hands", ",".join(HANDS), "--device", "cpu", "--eval-envs", "2", "--eval-episodes", "2",
              "--eval-hands", "train", "--allow-standin-retarget", "--results-dir", str(tmp_path / "res")]
    teacher(["--object", "box", *common, "--envs", "4", "--iters", "1", "--no-record",
             "--run-dir", str(tmp_path / "teachers" / "box"), "--env", "episode_length=30"])
    out = distill(["--objects", "box", *common, "--envs", "4", "--iters", "1",
                   "--teacher-runs", str(tmp_path / "teachers"), "--experts", str(tmp_path / "none.yaml"),
                   "--run-dir", str(tmp_path / "student"), "--start-state-fraction", "1.0",
                   "--start-stages", "grasp", "--eval-from-start-states"])
    record = json.loads(out["result_path"].read_text())
    assert record["kind"] == "grasp_start_eval" and out["result_path"].name.startswith("grasp_start_eval-student-")
    assert record["config"]["start_state_fraction"] == 1.0 and record["config"]["start_state_stages"] == ["grasp"]
    assert set(record["metrics"]["success"]) == set(HANDS) == set(record["metrics"]["teacher_success"])
    res = evaluate(["--ckpt", str(out["metrics"]["checkpoint"]), "--hands", ",".join(HANDS),
                    "--envs-per-hand", "2", "--episodes", "2", "--device", "cpu", "--allow-standin-retarget",
                    "--from-start-states", "--results-dir", str(tmp_path / "res")])
    saved = json.loads(res["result_path"].read_text())
    assert saved["kind"] == "grasp_start_eval" and saved["metrics"]["objects"] == ["box"]
    assert {h: saved["config"]["start_state_banks"][h]["box"]["states"] for h in HANDS} == \
        {h: len(s) for h, s in zip(HANDS, states)}


def test_finetune_trains_and_is_scored_from_grasps(captured, monkeypatch, tmp_path):
    import json

    cache, states = captured
    monkeypatch.setenv("CROSSDEX_CACHE", str(cache))
    common = ["--device", "cpu", "--eval-envs", "2", "--eval-episodes", "2", "--allow-standin-retarget",
              "--results-dir", str(tmp_path / "res")]
    pretrained = teacher(["--object", "box", "--hands", HANDS[0], *common, "--envs", "2", "--iters", "1",
                          "--eval-hands", "train", "--no-record", "--run-dir", str(tmp_path / "teacher"),
                          "--env", "episode_length=30"])
    out = finetune(["--hand", HANDS[1], "--from", str(pretrained["metrics"]["checkpoint"]), *common, "--envs", "2",
                    "--iters", "1", "--run-dir", str(tmp_path / "ft"), "--start-state-fraction", "1.0",
                    "--start-stages", "grasp", "--eval-from-start-states"])
    record = json.loads(out["result_path"].read_text())
    assert record["kind"] == "grasp_start_eval"
    assert out["result_path"].name.startswith(f"grasp_start_eval-finetune-{HANDS[1]}-crossdex-box-")
    assert record["config"]["start_state_fraction"] == 1.0 and record["config"]["start_state_stages"] == ["grasp"]
    assert record["config"]["from_start_states"] is True and list(record["metrics"]["success"]) == [HANDS[1]]


def test_object_banks_draw_every_row_of_each_objects_own_bank_only():
    from crossdex.envs.start_states import ObjectBanks, StartStates

    def bank(n: int, mark: float) -> StartStates:
        return StartStates(qpos=torch.full((n, 1), mark), qvel=torch.zeros(n, 1), targets=torch.zeros(n, 1),
                           actions=torch.zeros(n, 1), mount_offset=torch.zeros(n, 3), object_xy0=torch.zeros(n, 2),
                           stage=torch.zeros(n, dtype=torch.int64))

    banks = ObjectBanks.concat([bank(3, 0.0), bank(1, 1.0), bank(5, 2.0)])
    assert banks.offset.tolist() == [0, 3, 4] and banks.size.tolist() == [3, 1, 5]
    objects = torch.tensor([0, 1, 2] * 400)
    rows = banks.sample(objects, torch.Generator().manual_seed(0))
    torch.testing.assert_close(banks.states.qpos[rows, 0], objects.float())  # each world drew from its own bank
    assert {j: sorted(set(rows[objects == j].tolist())) for j in range(3)} == \
        {0: [0, 1, 2], 1: [3], 2: [4, 5, 6, 7, 8]}


def test_each_world_starts_from_the_bank_of_the_object_it_holds(tmp_path, monkeypatch):
    """Two objects x two hands from hand-made banks that differ in the object's start xy and the last hand action:
    every world starts where the bank of its own object and hand put it."""
    from crossdex.envs import start_states
    from crossdex.envs.grasp_env import NUM_ARM

    monkeypatch.setattr(start_states, "start_states_path", lambda obj, hand: tmp_path / obj / f"{hand}.npz")
    objects = ["025_mug", "054_softball"]
    env = GraspEnv(load_env_cfg(num_envs=8, hands=HANDS, objects=objects, device="cpu",
                                allow_standin_retarget=True, reset_arm_noise=0.0))
    marks = {}
    for i, g in enumerate(env.groups):
        for j, obj in enumerate(objects):
            w = int(torch.nonzero(g.world_object == j)[0])
            rows = lambda t: t[w:w + 1].clone().repeat(3, 1)  # noqa: E731
            mark = torch.tensor([0.01 * (j + 1), 0.03 * (i + 1)])
            qpos = rows(g.qpos)
            qpos[:, g.obj_qadr:g.obj_qadr + 2] += mark
            bank = start_states.StartStates(
                qpos=qpos, qvel=torch.zeros_like(rows(g.qvel)), targets=rows(g.ctrl),
                actions=torch.full((3, env.num_actions), 0.1 * (1 + j + 2 * i)), mount_offset=torch.zeros(3, 3),
                object_xy0=qpos[:, g.obj_qadr:g.obj_qadr + 2], stage=torch.full((3,), STAGE_NAMES.index("grasp")))
            save_start_states(bank, start_states.start_states_path(obj, HANDS[i]))
            marks[i, j] = (qpos[0, g.obj_qadr:g.obj_qadr + 2], bank.actions[0])
    env.close()
    env = GraspEnv(load_env_cfg(num_envs=8, hands=HANDS, objects=objects, device="cpu",
                                allow_standin_retarget=True, start_state_fraction=1.0))
    for i, g in enumerate(env.groups):
        for w in range(g.num_envs):
            e, j = env.slices[i].start + w, int(g.world_object[w])
            xy, actions = marks[i, j]
            torch.testing.assert_close(g.qpos[w, g.obj_qadr:g.obj_qadr + 2], xy)
            torch.testing.assert_close(env.object_xy0[e], xy)
            torch.testing.assert_close(env.actions[e, NUM_ARM:], actions[NUM_ARM:])
    assert sorted(set(env.object_index.tolist())) == [0, 1]
    env.close()


def test_hand_closure_is_0_for_the_open_and_1_for_the_closed_power_grasp():
    from crossdex.grasps.scripted import grasp_hand_actions

    env = box_env(2 * len(HANDS))
    acts = grasp_hand_actions(env)
    for name, expected in (("open", 0.0), ("closed", 1.0)):
        for i, g in enumerate(env.groups):
            g.qpos[:, g.hand_qadr[g.driven_idx]] = env.hand_targets(i, acts[name][None])[0]
        closure = approach_report.hand_closure(env, approach_report.closure_lines(env))
        assert torch.allclose(closure, torch.full((env.num_envs,), expected), atol=1e-4)


def test_scripted_finish_lift_targets_raise_the_palm_by_the_asked_height():
    import mujoco

    from crossdex.envs.actions import scale_to_limits

    env = box_env(len(HANDS))
    # elbow bent, palm above the table: the rises are inside the workspace (near the rest pose the arm is almost
    # straight and a rise with the palm's orientation kept can be out of reach)
    set_arm_pose(env, [0.0, 0.2, 0.4, 0.0, 0.2, 0.0])
    rise = torch.tensor([0.10, 0.05])
    arm = approach_report.lift_targets(env, rise)
    for i, g in enumerate(env.groups):
        d = mujoco.MjData(g.mjm)
        d.qpos[:] = g.qpos[0].numpy()
        mujoco.mj_kinematics(g.mjm, d)
        before = d.site_xpos[g.palm_site].copy()
        d.qpos[g.arm_qadr.numpy()] = scale_to_limits(arm[env.slices[i].start], g.arm_lo, g.arm_hi).numpy()
        mujoco.mj_kinematics(g.mjm, d)
        # damped IK without a pull to the zero pose: within 2 mm
        np.testing.assert_allclose(d.site_xpos[g.palm_site] - before, [0.0, 0.0, float(rise[i])], atol=0.002)


def test_scripted_finish_that_does_not_fit_the_rollout_is_refused(capsys):
    with pytest.raises(SystemExit) as exc:
        approach(["--ckpt", "unused.pt", "--steps", "200", "--script-finish", "100"])
    assert exc.value.code == 2
    assert "--script-finish 100 must be in [0, --steps - 160 = 40]" in capsys.readouterr().err


@pytest.mark.parametrize("argv, message", [
    (["--start-stages", "grasp"], "--start-stages: only with --from-start-states"),
    (["--from-start-states", "--start-stages", "grasp,lift"], "--start-stages: stages 'grasp,lift': choose from"),
])
def test_eval_start_stages_are_checked_before_anything_loads(argv, message, capsys):
    with pytest.raises(SystemExit) as exc:
        evaluate(["--ckpt", "unused.pt", *argv])
    assert exc.value.code == 2
    assert message in capsys.readouterr().err


def test_start_stages_option_defaults_to_the_hand_at_the_object():
    from crossdex.envs.start_states import start_stages_option

    assert start_stages_option(None, True) == ("pregrasp", "grasp")
    assert start_stages_option("reach,approach", True) == ("reach", "approach")
    assert start_stages_option(None, False) is None
    with pytest.raises(ValueError, match="--start-stages: only with --from-start-states"):
        start_stages_option("grasp", False)
    with pytest.raises(ValueError, match="--start-stages: stages 'lift': choose from reach"):
        start_stages_option("lift", True)


def test_the_stretched_out_rest_pose_is_close_to_singular_for_the_palm():
    """At the zero arm pose the palm can hardly move in one direction (a cartesian twist there needs large joint
    steps); with the elbow bent it moves freely. ``approach_report`` reports this as ``palm_reach_sigma``."""
    env = box_env(len(HANDS))
    sigma = {}
    for name, pose in (("rest", [0.0] * 6), ("bent", [0.0, 0.2, 0.4, 0.0, 0.2, 0.0])):
        set_arm_pose(env, pose)
        sigma[name] = approach_report.palm_reach_sigma(env)
    assert (sigma["rest"] < 0.01).all() and (sigma["bent"] > 0.05).all()  # m per rad
    assert (sigma["bent"] > 10 * sigma["rest"]).all()


def test_a_bank_is_refused_once_what_it_was_captured_from_changes(tmp_path, monkeypatch):
    import shutil

    from crossdex.envs.start_states import StartStates, bank_inputs, load_start_states
    from crossdex.hands import registry
    from crossdex.paths import CFG_DIR

    monkeypatch.setenv("CROSSDEX_CACHE", str(tmp_path))
    n, nq = 3, 5
    states = StartStates(qpos=torch.zeros(n, nq), qvel=torch.zeros(n, nq), targets=torch.zeros(n, 2),
                         actions=torch.zeros(n, 4), mount_offset=torch.zeros(n, 3), object_xy0=torch.zeros(n, 2),
                         stage=torch.full((n,), STAGE_NAMES.index("grasp")))
    inputs = bank_inputs("box", "allegro")
    assert {"cfg/hands/allegro.yaml", "robots/urdf/rm65_allegro_right.urdf", "object box"} <= set(inputs)
    assert any(name.startswith("robots/meshes/allegro/") for name in inputs)  # the simulated meshes count too
    save_start_states(states, start_states_path("box", "allegro"), inputs)
    assert len(load_start_states("box", "allegro", nq, nq, 2, 4)) == n
    hands = tmp_path / "hands"
    shutil.copytree(CFG_DIR / "hands", hands)
    with open(hands / "allegro.yaml", "a") as f:
        f.write("# edited\n")
    monkeypatch.setattr(registry, "HANDS_DIR", hands)
    with pytest.raises(AssetError, match=r"captured before cfg/hands/allegro\.yaml changed: run `crossdex "
                                         r"start-states --object box --hands allegro`"):
        load_start_states("box", "allegro", nq, nq, 2, 4)
    save_start_states(states, start_states_path("box", "allegro"))  # a bank that records no inputs is read as is
    assert len(load_start_states("box", "allegro", nq, nq, 2, 4)) == n
