"""Teacher training smoke test: 16 envs, 2 PPO iterations, checkpoint -> resume, evaluation JSON, bad checkpoints."""

from __future__ import annotations

import json
import shutil

import pytest
import torch
from conftest import command, parsed

from crossdex.cli.common import UsageError
from crossdex.cli.teacher import settings
from crossdex.errors import ConfigError, CrossDexError
from crossdex.rl.checkpoint import (CheckpointError, join_parts, load_checkpoint, prune_checkpoints, slim_checkpoint,
                                   split_file)
from crossdex.rl.train_teacher import latest_checkpoint

main = command("teacher")
eval_main = command("eval")


def parse_args(argv: list[str]):
    """The TeacherSettings of ``crossdex teacher ARGV``."""
    return settings(parsed("teacher", argv))


ARGS = ["--object", "box", "--hands", "allegro,ability", "--envs", "16", "--device", "cpu", "--eval-episodes", "4",
        "--eval-envs", "4", "--eval-hands", "train", "--allow-standin-retarget", "--save-interval", "1",
        "--record-steps", "20", "--env", "fall_height=0.15", "episode_length=40", "--scene", "hand_damping=0.2"]


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    root = tmp_path_factory.mktemp("teacher")
    first = main([*ARGS, "--iters", "2", "--run-dir", str(root / "run"), "--results-dir", str(root / "results")])
    return root, first


def test_training_writes_checkpoints_and_eval_json(trained):
    root, first = trained
    record = json.loads(first["result_path"].read_text())
    assert record["kind"] == "teacher_eval"
    m = record["metrics"]
    assert m["iterations"] == 2 and m["samples"] == 2 * 16 * 8
    assert m["throughput"]["iterations_timed"] == 2 and m["throughput"]["samples_per_s"] > 0
    assert set(m["success"]) == {"allegro", "ability"} and all(0.0 <= v <= 1.0 for v in m["success"].values())
    assert set(m["fall"]) == set(m["success"]) and all(m["success"][h] + m["fall"][h] <= 1.0 for h in m["fall"])
    assert m["criterion_steps"] == 30 and m["success_rule"] == "consecutive"
    # Both rules by default; the first is metrics.success, and the official test (forced lift) is kept beside it.
    assert set(m["by_success_rule"]) == {"consecutive", "forced_lift"}
    assert m["by_success_rule"]["consecutive"] == {"success": m["success"], "fall": m["fall"]}
    assert set(m["by_success_rule"]["forced_lift"]["success"]) == {"allegro", "ability"}
    # Scored from the run's own start and from the official code's (cfg/starts.yaml); the first is the headline.
    assert m["start"] == "own" and set(m["by_start"]) == {"own", "official"}
    assert m["by_start"]["own"] == m["by_success_rule"]
    assert set(m["by_start"]["official"]["forced_lift"]["success"]) == {"allegro", "ability"}
    for key in ("command", "commit", "device", "date", "wall_s", "config"):
        assert key in record
    assert latest_checkpoint(root / "run").name == "model_1.pt"
    # Two chunks of one iteration (--save-interval 1), one tensorboard file: the writer stays open between them.
    assert len(list((root / "run").glob("events.out.tfevents.*"))) == 1


def test_rollout_is_recorded_to_mcap_and_actor_exported_to_onnx(trained):
    from mcap.reader import make_reader

    root, first = trained
    artifacts = first["metrics"]["artifacts"]
    with open(artifacts["mcap"], "rb") as f:
        reader = make_reader(f)
        topics = {channel.topic for channel in reader.get_summary().channels.values()}
        count = sum(1 for _ in reader.iter_messages(topics=["/allegro/state"]))
    assert {"/allegro/state", "/allegro/action", "/allegro/reward", "/ability/state"} <= topics
    assert count == 20
    import onnx

    model = onnx.load(artifacts["onnx"])
    assert model.graph.output


def test_resume_restores_iteration_and_optimizer(trained):
    root, _ = trained
    saved = load_checkpoint(latest_checkpoint(root / "run"))
    resumed = main([*ARGS, "--iters", "3", "--run-dir", str(root / "run"), "--results-dir", str(root / "results"),
                    "--resume"])
    assert resumed["metrics"]["iterations"] == 3
    final = load_checkpoint(latest_checkpoint(root / "run"))
    assert final["iter"] == saved["iter"] + 1
    # Adam's step counter continued from the saved state instead of starting again.
    step = lambda ckpt: max(float(s["step"]) for s in ckpt["optimizer_state_dict"]["state"].values())  # noqa: E731
    assert step(final) > step(saved)
    # One run across the resume: the checkpoints and both result files name the same run id.
    assert final["infos"]["run_id"] == saved["infos"]["run_id"] == resumed["metrics"]["run_id"]


def test_samples_count_on_across_a_resume_with_fewer_envs(trained, tmp_path):
    root, _ = trained
    first = load_checkpoint(root / "run" / "model_1.pt")
    assert first["infos"]["samples"] == 2 * 16 * 8
    run = tmp_path / "run"
    run.mkdir()
    shutil.copy(root / "run" / "model_1.pt", run)
    fewer = [("8" if a == "16" else a) for a in ARGS]
    done = main([*fewer, "--iters", "3", "--run-dir", str(run), "--resume", "--no-record", "--results-dir",
                 str(tmp_path)])
    assert done["metrics"]["samples"] == 2 * 16 * 8 + 1 * 8 * 8
    assert load_checkpoint(latest_checkpoint(run))["infos"]["samples"] == 2 * 16 * 8 + 1 * 8 * 8
    assert done["metrics"]["run_id"] == first["infos"]["run_id"]  # moved to another folder: still the same run


def test_resume_with_other_env_settings_is_refused(trained, tmp_path):
    root, _ = trained
    other = [("fall_height=0.25" if a == "fall_height=0.15" else a) for a in ARGS]
    with pytest.raises(ConfigError, match=r"trained with env.fall_height = 0.15, this run has 0.25"):
        main([*other, "--iters", "9", "--run-dir", str(root / "run"), "--resume"])
    # Deliberately (--resume-with-new-settings) it continues, and the new checkpoint has the new settings.
    run = tmp_path / "run"
    run.mkdir()
    shutil.copy(latest_checkpoint(root / "run"), run)
    done = main([*other, "--iters", str(load_checkpoint(latest_checkpoint(run))["iter"] + 2), "--run-dir", str(run),
                 "--resume", "--resume-with-new-settings", "--no-record", "--results-dir", str(tmp_path)])
    assert load_checkpoint(latest_checkpoint(run))["infos"]["env"]["env_cfg"]["fall_height"] == 0.25
    assert done["metrics"]["iterations"] == load_checkpoint(latest_checkpoint(run))["iter"] + 1


def test_corrupt_checkpoint_is_rejected_with_a_clear_error(tmp_path):
    bad = tmp_path / "model_5.pt"
    bad.write_bytes(b"this is not a checkpoint")
    with pytest.raises(CheckpointError, match="model_5.pt is corrupt") as caught:
        load_checkpoint(bad)
    assert "weights_only` set to `False`" not in str(caught.value) and "\n" not in str(caught.value)
    torch.save({"weights": torch.zeros(2)}, tmp_path / "other.pt")
    with pytest.raises(CheckpointError, match="lacks iter and one of actor_state_dict"):
        load_checkpoint(tmp_path / "other.pt")


def test_split_and_join_round_trip(trained, tmp_path):
    root, _ = trained
    ckpt = latest_checkpoint(root / "run")
    parts = split_file(ckpt, tmp_path / "parts", part_bytes=1 << 20)
    assert len(parts) > 1
    joined = join_parts(parts[0], tmp_path / "joined.pt")
    assert joined.read_bytes() == ckpt.read_bytes()
    assert load_checkpoint(joined)["iter"] == load_checkpoint(ckpt)["iter"]


def test_slim_checkpoint_keeps_the_weights_and_refuses_a_resume(trained, tmp_path):
    root, _ = trained
    ckpt = latest_checkpoint(root / "run")
    run = tmp_path / "run"
    slim = slim_checkpoint(ckpt, run / ckpt.name)
    full, small = load_checkpoint(ckpt), load_checkpoint(slim)
    assert "optimizer_state_dict" in full and "optimizer_state_dict" not in small
    assert small["iter"] == full["iter"] and small["infos"] == full["infos"]
    for key in ("actor_state_dict", "critic_state_dict"):
        assert all(torch.equal(full[key][n], small[key][n]) for n in full[key])
    assert slim.stat().st_size < 0.6 * ckpt.stat().st_size
    with pytest.raises(CheckpointError, match=r"has no optimizer state \(a slim checkpoint\)"):
        main([*ARGS, "--iters", str(full["iter"] + 2), "--run-dir", str(run), "--resume", "--no-record"])
    # --init-from continues the run from its weights with a fresh optimizer: same run, iterations counted on
    done = main([*ARGS, "--iters", str(full["iter"] + 2), "--run-dir", str(tmp_path / "more"), "--init-from",
                 str(slim), "--no-record", "--results-dir", str(tmp_path)])
    assert done["metrics"]["iterations"] == full["iter"] + 2 and done["metrics"]["run_id"] == full["infos"]["run_id"]
    assert json.loads(done["result_path"].read_text())["config"]["init_from"] == str(slim)


def test_training_time_is_cut_to_the_stop_time():
    from crossdex.rl.runner import training_seconds

    assert training_seconds(None, None, 100.0) is None
    assert training_seconds(2.0, None, 100.0) == 120.0
    assert training_seconds(2.0, 160.0, 100.0) == 60.0  # the stop time comes first
    assert training_seconds(None, 400.0, 100.0) == 300.0
    assert training_seconds(1.0, 50.0, 100.0) == 0.0  # already past it


def test_eval_scores_a_checkpoint_on_an_unseen_hand(trained, tmp_path):
    root, _ = trained
    out = eval_main(["--ckpt", str(latest_checkpoint(root / "run")), "--hands", "leap", "--envs-per-hand", "4",
                     "--episodes", "4", "--device", "cpu", "--allow-standin-retarget", "--results-dir", str(tmp_path)])
    assert set(out["metrics"]["success"]) == {"leap"} and out["metrics"]["object"] == "box"
    # The evaluation env has the physics and settings of training, --env / --scene overrides included.
    config = json.loads(out["result_path"].read_text())["config"]
    assert config["fall_height"] == 0.15 and config["scene"]["hand_damping"] == 0.2
    assert config["action_mode"] == "eigengrasp" and config["scene"]["substeps"] == 4
    # ... and names the overrides it was trained with, so `make tables` can give it the run's recipe
    assert config["env_overrides"] == {"fall_height": 0.15, "episode_length": 40}
    assert config["scene_overrides"] == {"hand_damping": 0.2} and config["ppo_overrides"] == {}
    assert out["metrics"]["success_rule"] == "consecutive"
    forced = eval_main(["--ckpt", str(latest_checkpoint(root / "run")), "--hands", "leap", "--envs-per-hand", "4",
                        "--episodes", "4", "--device", "cpu", "--allow-standin-retarget", "--results-dir",
                        str(tmp_path), "--success-rule", "forced_lift"])
    assert forced["metrics"]["success_rule"] == "forced_lift" and set(forced["metrics"]["success"]) == {"leap"}


def test_compact_model_scores_like_its_checkpoint_and_enters_the_manifest(trained, tmp_path):
    """models/: the actor alone, linear layers in fp16, far smaller than the checkpoint; `crossdex eval` scores it (the
    official start here) and its actions match the checkpoint's to fp16 precision; the manifest names it."""
    from crossdex.envs import GraspEnv, load_env_cfg
    from crossdex.rl.checkpoint_eval import policy_from_checkpoint

    export_main = command("export-model")

    root, first = trained
    ckpt = latest_checkpoint(root / "run")
    entry = export_main(["--ckpt", str(ckpt), "--name", "teacher-box", "--result", str(first["result_path"]),
                         "--models-dir", str(tmp_path)])
    model = tmp_path / "teacher-box.pt"
    assert model.stat().st_size < 0.3 * ckpt.stat().st_size
    manifest = json.loads((tmp_path / "manifest.json").read_text())["models"]
    assert [m["file"] for m in manifest] == ["teacher-box.pt"] and manifest[0]["sha256"] == entry["sha256"]
    full = load_checkpoint(ckpt)  # the fixture's newest checkpoint (other tests may have trained it on)
    assert entry["iteration"] == full["iter"] and entry["samples"] == full["infos"]["samples"]
    assert entry["hands"] == ["allegro", "ability"]
    assert entry["success"] == json.loads(first["result_path"].read_text())["metrics"]["success"]
    small = load_checkpoint(model)
    weights = [t for n, t in small["actor_state_dict"].items() if n.endswith("weight")]
    assert weights and all(t.dtype == torch.float16 for t in weights)
    env = GraspEnv(load_env_cfg(num_envs=4, hands=["allegro"], objects=["box"], allow_standin_retarget=True))
    obs = env.get_observations()
    full_actions = policy_from_checkpoint(load_checkpoint(ckpt), env, "cpu")(obs)
    small_actions = policy_from_checkpoint(small, env, "cpu")(obs)
    assert torch.allclose(full_actions, small_actions, atol=2e-2)
    out = eval_main(["--ckpt", str(model), "--hands", "allegro", "--envs-per-hand", "4", "--episodes", "4",
                     "--device", "cpu", "--allow-standin-retarget", "--start", "official", "--results-dir",
                     str(tmp_path)])
    assert out["metrics"]["start"] == "official" and set(out["metrics"]["success"]) == {"allegro"}


class _FakeRunner:
    """Counts like rsl-rl's runner: learn(n) runs iterations current .. current + n - 1 and stays on the last."""

    def __init__(self, clock: list[float], start: int = 0):
        self.current_learning_iteration, self.clock, self.calls = start, clock, []
        self.cfg, self.closed, self.logger = {"save_interval": 3}, 0, _FakeLogger()

    def close_log_writer(self) -> None:
        self.closed += 1

    def learn(self, num_learning_iterations: int, init_at_random_ep_len: bool = False) -> None:
        self.calls.append((self.current_learning_iteration, num_learning_iterations, init_at_random_ep_len))
        start = self.current_learning_iteration
        for it in range(start, start + num_learning_iterations):
            self.clock[0] += 1  # one second per iteration
            self.logger.log(it=it, start_it=start, total_it=start + num_learning_iterations)
        self.current_learning_iteration += num_learning_iterations - 1


class _FakeLogger:
    def __init__(self):
        self.lines: list[tuple[int, int, int]] = []

    def log(self, *, it: int, start_it: int, total_it: int) -> None:
        self.lines.append((it, start_it, total_it))


def test_prune_checkpoints_keeps_the_newest_by_iteration(tmp_path):
    for it in (2, 10, 9, 100):
        (tmp_path / f"model_{it}.pt").write_bytes(b"x")
    (tmp_path / "student_1.pt").write_bytes(b"x")
    deleted = prune_checkpoints(tmp_path, keep=2)
    assert sorted(p.name for p in deleted) == ["model_2.pt", "model_9.pt"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["model_10.pt", "model_100.pt", "student_1.pt"]
    with pytest.raises(ValueError, match="keep=0"):
        prune_checkpoints(tmp_path, keep=0)


def test_learn_until_chunks_and_stops_before_the_time_limit(monkeypatch):
    from crossdex.rl import runner as runner_mod

    clock = [0.0]
    monkeypatch.setattr(runner_mod.time, "time", lambda: clock[0])
    fake = _FakeRunner(clock)
    assert runner_mod.CrossDexRunner.learn_until(fake, 10, chunk=3) == 10
    assert fake.calls == [(0, 3, True), (3, 3, False), (6, 3, False), (9, 1, False)]
    assert fake.current_learning_iteration == 9
    assert fake.cfg["save_interval"] == 3 and fake.closed == 1  # restored, and one writer closed at the end
    assert fake.logger.lines[4] == (4, 0, 10)  # progress over the whole run, not over the chunk 3 .. 5
    assert "log" not in vars(fake.logger)
    # Resumed at 10 with 7 s left: two chunks of 3 s fit, a third would end at 9 s.
    fake = _FakeRunner(clock, start=10)
    assert runner_mod.CrossDexRunner.learn_until(fake, 100, time_limit_s=7, chunk=3) == 6
    assert [c[0] for c in fake.calls] == [10, 13] and fake.current_learning_iteration == 15
    assert fake.logger.lines[0] == (10, 10, 17)  # at 1 s per iteration the 7 s limit ends after iteration 16
    # A finished run resumed (10 iterations done, 10 asked for): nothing trained, the last completed one is 9.
    fake = _FakeRunner(clock, start=10)
    assert runner_mod.CrossDexRunner.learn_until(fake, 10) == 0
    assert fake.calls == [] and fake.current_learning_iteration == 9


def test_settings_difference_names_the_first_nested_key_both_sides_have():
    from crossdex.rl.env_settings import settings_difference

    saved = ({"fall_height": 0.2, "reward": {"tip_near": 0.12}}, {"substeps": 4})
    assert settings_difference(saved, saved) is None
    newer = ({"fall_height": 0.2, "reward": {"tip_near": 0.12, "added_later": 1.0}}, {"substeps": 4})
    assert settings_difference(saved, newer) is None  # a setting the checkpoint predates is no difference
    other = ({"fall_height": 0.2, "reward": {"tip_near": 0.1}}, {"substeps": 2})
    assert settings_difference(saved, other) == ("env.reward.tip_near", 0.12, 0.1)


def test_ppo_overrides_set_dotted_keys_and_name_the_valid_ones():
    from crossdex.rl.config import load_train_cfg

    cfg = load_train_cfg(16, overrides={"actor.distribution_cfg.init_std": 0.3, "algorithm.entropy_coef": 0.01})
    assert cfg["actor"]["distribution_cfg"]["init_std"] == 0.3 and cfg["algorithm"]["entropy_coef"] == 0.01
    assert load_train_cfg(16)["actor"]["distribution_cfg"]["init_std"] == 0.8  # the yaml itself is untouched
    with pytest.raises(ConfigError, match="unknown key 'actor.distribution_cfg.init_sdt'.*init_std"):
        load_train_cfg(16, overrides={"actor.distribution_cfg.init_sdt": 0.3})
    with pytest.raises(SystemExit):  # the CLI refuses the typo before building an env
        main([*ARGS, "--iters", "1", "--ppo", "algorithm.gama=0.9"])


def test_a_run_that_fails_before_writing_leaves_no_run_folder(tmp_path):
    run = tmp_path / "runs" / "nope"
    with pytest.raises(CrossDexError, match="unknown object 'nope'"):
        main([*ARGS, "--object", "nope", "--iters", "1", "--run-dir", str(run)])
    assert not run.exists()
    kept = tmp_path / "kept"  # a folder that was there before is left alone
    kept.mkdir()
    with pytest.raises(CrossDexError, match="unknown object 'nope'"):
        main([*ARGS, "--object", "nope", "--iters", "1", "--run-dir", str(kept)])
    assert kept.is_dir()


def test_unknown_eval_rule_is_refused_before_training(capsys):
    with pytest.raises(SystemExit):
        main([*ARGS, "--iters", "1", "--eval-rules", "consecutive,forced"])
    assert "success_rule 'forced' is not one of consecutive, cumulative, forced_lift" in capsys.readouterr().err


def test_a_recipe_fills_the_overrides_the_command_line_leaves_out():
    from crossdex.rl.config import load_recipe, recipe_names

    assert "grasp-curriculum" in recipe_names()
    recipe = load_recipe("grasp-curriculum")
    assert recipe["env"]["arm_action"] == "cartesian" and recipe["scene"] == {} and recipe["ppo"] == {}
    args = parse_args([*ARGS, "--recipe", "grasp-curriculum", "--env", "start_state_fraction=0.25",
                       "--scene", "substeps=2", "contact_solref=[0.02,1.0]"])
    assert args.env["start_state_fraction"] == 0.25 and args.env["arm_rest_pose"] == [0.0, 0.0, 0.8, 0.0, 0.0, 0.0]
    assert args.scene == {"hand_damping": 0.2, "substeps": 2, "contact_solref": [0.02, 1.0]}  # ARGS' and these
    assert args.recipe == "grasp-curriculum"
    # a flag given twice adds to the first (tools/offline/start.sh appends a teacher's own arguments), the later
    # value of a key winning
    args = parse_args([*ARGS, "--scene", "substeps=2", "cone=elliptic", "--scene", "substeps=8",
                       "--env", "episode_length=200", "--env", "success_steps=10"])
    assert args.scene == {"hand_damping": 0.2, "substeps": 8, "cone": "elliptic"}
    assert args.env == {"fall_height": 0.15, "episode_length": 200, "success_steps": 10}
    with pytest.raises(UsageError, match="unknown recipe 'grasp-curiculum'; valid: grasp-curriculum"):
        parse_args([*ARGS, "--recipe", "grasp-curiculum"])


def test_start_official_replaces_the_recipes_start_and_yields_to_the_command_line():
    args = parse_args([*ARGS, "--recipe", "grasp-curriculum", "--start", "official", "--env", "reset_hand_noise=0.1"])
    assert args.env["arm_rest_pose"] == [0.0] * 6 and args.env["reset_arm_noise_unit"] == "range"
    assert args.env["reset_hand_noise"] == 0.1 and args.env["arm_action"] == "cartesian"
    assert args.start == "official" and args.eval_starts == ("own", "official")
    for flag in ("--start", "--eval-starts"):
        with pytest.raises(UsageError, match="start 'zero' is not one of own, official"):
            parse_args([*ARGS, flag, "zero"])


def test_a_start_that_is_the_runs_own_is_scored_once(monkeypatch):
    """Trained from the official start, the run's own start and the official one draw alike: each hand and rule is
    rolled out once and both starts report it; from its own (other) start a run is rolled out for each."""
    import crossdex.rl.train_teacher as tt

    calls = []

    def fake_outcomes(env, policy, episodes, criterion_steps, success_rule):
        calls.append((env.hands[0].name, success_rule, env.cfg.reset_hand_noise))
        return {env.hands[0].name: {"success": 0.5, "fall": 0.25}}

    monkeypatch.setattr(tt, "evaluate_outcomes", fake_outcomes)
    args = parse_args([*ARGS, "--start", "official", "--eval-rules", "forced_lift"])
    by_start, _ = tt.evaluate_hands(args, None, ["allegro"], 4, ["allegro"])
    assert calls == [("allegro", "forced_lift", 0.2)]
    assert by_start["own"] == by_start["official"] == {"forced_lift": {"success": {"allegro": 0.5},
                                                                      "fall": {"allegro": 0.25}}}
    calls.clear()
    tt.evaluate_hands(parse_args([*ARGS, "--eval-rules", "forced_lift"]), None, ["allegro"], 4, ["allegro"])
    assert calls == [("allegro", "forced_lift", 0.0), ("allegro", "forced_lift", 0.2)]


@pytest.mark.parametrize("name", ["grasp-curriculum", "grasp-curriculum-tall", "grasp-curriculum-tall-elliptic"])
def test_every_shipped_recipe_builds_valid_configs(name):
    from crossdex.envs import load_env_cfg
    from crossdex.rl.config import load_recipe, load_train_cfg, recipe_names
    from crossdex.scene.config import load_scene_cfg

    assert name in recipe_names()
    recipe = load_recipe(name)
    cfg = load_env_cfg(num_envs=16, hands=["allegro"], objects=["box"], device="cpu", **recipe["env"])
    assert cfg.arm_action == "cartesian" and 0.0 < cfg.start_state_fraction < 1.0 and cfg.reward.fall_penalty > 0
    load_scene_cfg(**recipe["scene"])
    load_train_cfg(1, overrides=recipe["ppo"])


def test_a_recipe_file_with_a_bad_section_is_refused(tmp_path, monkeypatch):
    from crossdex.rl import config

    (tmp_path / "recipes").mkdir()
    (tmp_path / "recipes" / "odd.yaml").write_text("env: {}\nppo_overrides: {}\n")
    (tmp_path / "recipes" / "flat.yaml").write_text("env: [1, 2]\n")
    monkeypatch.setattr(config, "CFG_DIR", tmp_path)
    with pytest.raises(ConfigError, match="unknown section 'ppo_overrides'; valid: env, scene, ppo"):
        config.load_recipe("odd")
    with pytest.raises(ConfigError, match="env must be a mapping of overrides"):
        config.load_recipe("flat")


def test_arm_init_std_starts_only_the_arm_actions_at_their_own_noise(tmp_path):
    out = main([*ARGS, "--iters", "1", "--run-dir", str(tmp_path / "run"), "--results-dir", str(tmp_path / "res"),
                "--no-record", "--ppo", "runner.arm_init_std=0.1"])
    ckpt = load_checkpoint(latest_checkpoint(out["run_dir"]))
    std = ckpt["actor_state_dict"]["distribution.std_param"]
    assert std.shape[0] == 6 + 9
    assert torch.allclose(std[:6], torch.full((6,), 0.1), atol=0.02)  # one PPO update moves it a little
    assert torch.allclose(std[6:], torch.full((9,), 0.8), atol=0.02)
    assert json.loads(out["result_path"].read_text())["config"]["ppo_overrides"] == {"runner.arm_init_std": 0.1}
