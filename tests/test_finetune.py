"""Finetuning on an unseen hand: a 2-iteration teacher (allegro, box) finetuned on LEAP with 16 envs, KL to the
frozen pretrained actor, resume, method checks, No-Pretrain, the KL term in the loss, retarget training on demand."""

from __future__ import annotations

import json

import pytest
import torch
from conftest import command

from crossdex.errors import ConfigError, CrossDexError
from crossdex.rl.checkpoint import load_checkpoint
from crossdex.rl.train_teacher import latest_checkpoint

finetune, train_teacher = command("finetune"), command("teacher")

TEACHER = ["--object", "box", "--hands", "allegro", "--envs", "16", "--device", "cpu", "--eval-episodes", "1",
           "--eval-envs", "1", "--eval-hands", "train", "--allow-standin-retarget", "--save-interval", "1",
           "--no-record", "--env", "episode_length=40"]
FINETUNE = ["--hand", "leap", "--envs", "16", "--device", "cpu", "--eval-episodes", "1", "--eval-envs", "1",
            "--allow-standin-retarget", "--save-interval", "1"]


@pytest.fixture(scope="module")
def teacher(tmp_path_factory):
    root = tmp_path_factory.mktemp("finetune")
    train_teacher([*TEACHER, "--iters", "2", "--run-dir", str(root / "teacher"), "--results-dir", str(root / "res")])
    return root, latest_checkpoint(root / "teacher")


@pytest.fixture(scope="module")
def finetuned(teacher):
    root, ckpt = teacher
    out = finetune([*FINETUNE, "--from", str(ckpt), "--iters", "2", "--run-dir", str(root / "ft"),
                    "--results-dir", str(root / "res"), "--eval-rules", "forced_lift,consecutive"])
    return root, ckpt, out


def _differs(a: dict, b: dict) -> bool:
    return any(not torch.equal(a[k], b[k]) for k in a)


def test_finetune_writes_checkpoints_and_result(finetuned):
    root, ckpt, out = finetuned
    record = json.loads(out["result_path"].read_text())
    assert record["kind"] == "finetune_eval"
    m = record["metrics"]
    assert (m["hand"], m["method"], m["from"], m["objects"], m["iterations"]) == ("leap", "crossdex", str(ckpt),
                                                                                   ["box"], 2)
    assert set(m["success"]) == {"leap"} and 0.0 <= m["success"]["leap"] <= 1.0
    assert m["success_rule"] == "forced_lift" and set(m["by_success_rule"]) == {"forced_lift", "consecutive"}
    assert m["by_success_rule"]["forced_lift"]["success"] == m["success"] and set(m["fall"]) == {"leap"}
    assert m["kl_coef"] == pytest.approx(0.1) and m["pretrained_hands"] == ["allegro"]
    assert record["config"]["action_mode"] == "eigengrasp" and record["config"]["hand"] == "leap"
    assert latest_checkpoint(root / "ft").name == "model_1.pt"


def test_a_bad_evaluation_rule_is_refused_before_training(teacher, capsys):
    _, ckpt = teacher
    with pytest.raises(SystemExit):
        finetune([*FINETUNE, "--from", str(ckpt), "--eval-rules", "forced_lift,held"])
    assert "held" in capsys.readouterr().err


def test_kl_is_zero_at_the_start_and_positive_after_updates(finetuned):
    kl = finetuned[2]["metrics"]["kl_to_pretrained"]
    assert kl["before"] == 0.0
    assert kl["after"] > 1e-6


def test_prior_stays_the_frozen_pretrained_actor(finetuned):
    root, ckpt, _ = finetuned
    pretrained = load_checkpoint(ckpt)["actor_state_dict"]
    final = load_checkpoint(latest_checkpoint(root / "ft"))
    assert set(final["prior_state_dict"]) == set(pretrained)
    assert not _differs(final["prior_state_dict"], pretrained)
    assert _differs(final["actor_state_dict"], pretrained)  # the finetuned actor moved away from pi0
    assert final["infos"]["finetune"] == {"hand": "leap", "method": "crossdex", "kl_coef": 0.1, "from": str(ckpt)}
    assert final["infos"]["env"]["hands"] == ["leap"]


def test_resume_continues_iterations_optimizer_and_prior(finetuned):
    root, ckpt, _ = finetuned
    saved = load_checkpoint(latest_checkpoint(root / "ft"))
    out = finetune([*FINETUNE, "--from", str(ckpt), "--iters", "3", "--run-dir", str(root / "ft"),
                    "--results-dir", str(root / "res"), "--resume"])
    assert out["metrics"]["iterations"] == 3
    final = load_checkpoint(latest_checkpoint(root / "ft"))
    assert final["iter"] == saved["iter"] + 1
    step = lambda c: max(float(s["step"]) for s in c["optimizer_state_dict"]["state"].values())  # noqa: E731
    assert step(final) > step(saved)
    assert not _differs(final["prior_state_dict"], load_checkpoint(ckpt)["actor_state_dict"])
    # the resumed run starts where the saved actor was, not at the prior
    assert out["metrics"]["kl_to_pretrained"]["before"] > 0.0
    with pytest.raises(ConfigError, match="kl_coef=0.1"):
        finetune([*FINETUNE, "--from", str(ckpt), "--iters", "4", "--run-dir", str(root / "ft"), "--kl-coef", "0.5",
                  "--results-dir", str(root / "res"), "--resume"])


def test_method_is_checked_against_the_checkpoint(teacher, tmp_path):
    _, ckpt = teacher
    with pytest.raises(ConfigError, match="trained as crossdex.*not --method mt_raw_a"):
        finetune([*FINETUNE, "--from", str(ckpt), "--method", "mt_raw_a", "--run-dir", str(tmp_path)])
    with pytest.raises(ConfigError, match="pass --from"):
        finetune([*FINETUNE, "--object", "box", "--run-dir", str(tmp_path)])
    with pytest.raises(CrossDexError, match="unknown hand 'leapp'"):
        finetune([*FINETUNE[2:], "--hand", "leapp", "--from", str(ckpt), "--run-dir", str(tmp_path)])


def test_no_pretrain_starts_from_random_weights_without_kl(teacher):
    root, ckpt = teacher
    out = finetune([*FINETUNE, "--from", str(ckpt), "--method", "no_pretrain", "--iters", "1", "--seed", "1",
                    "--run-dir", str(root / "scratch"), "--results-dir", str(root / "res")])
    m = out["metrics"]
    assert (m["method"], m["kl_coef"], m["kl_to_pretrained"], m["pretrained_hands"]) == ("no_pretrain", 0.0, None, [])
    final = load_checkpoint(latest_checkpoint(root / "scratch"))
    pretrained = load_checkpoint(ckpt)["actor_state_dict"]
    first = next(k for k in pretrained if k.endswith("weight"))
    # one PPO iteration moves random weights a little; they are nowhere near the teacher's
    assert (final["actor_state_dict"][first] - pretrained[first]).abs().mean() > 1e-3


def _runner(kl_coef: float):
    from crossdex.envs import GraspEnv, load_env_cfg
    from crossdex.rl.finetune import FinetuneRunner, finetune_train_cfg

    torch.manual_seed(0)
    env = GraspEnv(load_env_cfg(num_envs=8, hands=["allegro"], objects=["box"], device="cpu",
                                allow_standin_retarget=True))
    return FinetuneRunner(env, finetune_train_cfg(8, kl_coef, 0, None), {}, log_dir=None, device="cpu")


def test_kl_term_enters_the_loss():
    """Same seeds, same rollout: beta = 100 keeps the updated policy much closer to pi0 than beta = 0."""
    kls, losses = {}, {}
    for beta in (0.0, 100.0):
        runner = _runner(beta)
        update = runner.alg.update
        runner.alg.update = lambda update=update, beta=beta: losses.setdefault(beta, update())
        runner.learn(1)
        kls[beta] = runner.alg.prior_kl(runner.env.get_observations())
    assert "kl_prior" in losses[100.0] and "kl_prior" not in losses[0.0]
    assert kls[0.0] > 0.0
    assert kls[100.0] < 0.5 * kls[0.0]


def test_missing_retarget_net_is_trained_first(monkeypatch, tmp_path):
    from crossdex.retarget import network, training
    from crossdex.rl.finetune import ensure_retarget_net

    calls = []
    weights = tmp_path / "net-k3-vector.pt"
    monkeypatch.setattr(network, "net_paths", lambda hand, k, objective: (weights, tmp_path / "card.json"))

    def fake_train(settings):  # a net and a card recording the current inputs, as training writes them
        calls.append((settings.hand, settings.k, settings.objective))
        weights.write_bytes(b"trained")
        fingerprint = network.inputs_fingerprint(network.net_inputs("leap", 3, "vector"))
        (tmp_path / "card.json").write_text(json.dumps({"inputs_sha256": fingerprint}))
        return [{}]

    monkeypatch.setattr(training, "train_nets", fake_train)
    settings = {"action_mode": "eigengrasp", "num_eigengrasps": 3, "retarget_objective": "vector"}
    ensure_retarget_net("leap", settings, allow_standin=True)
    ensure_retarget_net("leap", {**settings, "action_mode": "raw"}, allow_standin=False)
    assert calls == []
    ensure_retarget_net("leap", settings, allow_standin=False)
    assert calls == [("leap", 3, "vector")]
    ensure_retarget_net("leap", settings, allow_standin=False)  # now present: not trained again
    assert len(calls) == 1
    weights.unlink()

    def failing(settings):
        raise CrossDexError("no hand")

    monkeypatch.setattr(training, "train_nets", failing)
    with pytest.raises(CrossDexError, match="retarget network of leap failed"):
        ensure_retarget_net("leap", settings, allow_standin=False)


def test_env_overrides_change_the_finetuning_env_and_are_recorded(teacher, tmp_path):
    """``--env`` replaces a pretrained setting (a bent-elbow rest pose): the env, the result and the checkpoint
    have it, and the run's recipe adds it to the teacher's; a run key or an unknown key is refused."""
    root, ckpt = teacher
    bent = [0.0, 0.0, 0.8, 0.0, 0.0, 0.0]
    out = finetune([*FINETUNE, "--from", str(ckpt), "--iters", "1", "--run-dir", str(tmp_path / "bent"),
                    "--results-dir", str(tmp_path / "res"), "--env", "arm_rest_pose=[0,0,0.8,0,0,0]"])
    config = json.loads(out["result_path"].read_text())["config"]
    assert config["finetune_env_overrides"] == {"arm_rest_pose": bent} and config["arm_rest_pose"] == bent
    # the recipe: the teacher's own --env with this run's on top, in the result and in the checkpoints
    assert config["env_overrides"] == {"episode_length": 40, "arm_rest_pose": bent}
    infos = load_checkpoint(latest_checkpoint(tmp_path / "bent"))["infos"]
    assert infos["env"]["env_cfg"]["arm_rest_pose"] == bent
    assert infos["overrides"]["env_overrides"] == config["env_overrides"]
    with pytest.raises(ConfigError, match=r"trained with env.arm_rest_pose = \[0.0, 0.0, 0.8.*same --env"):
        finetune([*FINETUNE, "--from", str(ckpt), "--iters", "2", "--run-dir", str(tmp_path / "bent"), "--resume",
                  "--results-dir", str(tmp_path / "res")])  # resumed without the bent pose
    with pytest.raises(SystemExit):  # a setting of the run itself: one usage line
        finetune([*FINETUNE, "--from", str(ckpt), "--env", "num_envs=4"])
    with pytest.raises(ConfigError, match="unknown key 'arm_rest'"):
        finetune([*FINETUNE, "--from", str(ckpt), "--run-dir", str(tmp_path / "x"), "--env", "arm_rest=[0]"])


def test_a_compact_model_finetunes_with_a_fresh_critic(teacher, capsys):
    """models/ ships actors alone (crossdex.rl.model_file): finetuning from one starts the critic afresh."""
    from crossdex.rl.model_file import compact_actor

    root, ckpt = teacher
    compact = compact_actor(ckpt, root / "compact.pt")
    out = finetune([*FINETUNE, "--from", str(compact), "--iters", "1", "--run-dir", str(root / "ft-compact"),
                    "--results-dir", str(root / "res-compact")])
    assert "holds an actor alone (a compact model): the critic starts fresh" in capsys.readouterr().out
    record = json.loads(out["result_path"].read_text())
    assert record["config"]["load_critic"] is False and record["metrics"]["from"] == str(compact)
