"""Distillation smoke test: 2 objects x 2 hands, 16 envs, teachers trained for 2 iterations here, 2 DAgger iterations."""

from __future__ import annotations

import json

import pytest
import torch
from conftest import command

from crossdex.errors import ConfigError, CrossDexError
from crossdex.rl.checkpoint import load_checkpoint, newest_checkpoint
from crossdex.paths import REPO_ROOT
from crossdex.rl.experts import find_experts
from crossdex.rl.student import StudentCfg, StudentPolicy

OBJECTS = ["025_mug", "054_softball"]
HANDS = "allegro,ability"
teacher, distill, evaluate = command("teacher"), command("distill"), command("eval")
COMMON = ["--hands", HANDS, "--envs", "16", "--device", "cpu", "--eval-episodes", "4", "--eval-envs", "4",
          "--allow-standin-retarget", "--save-interval", "1"]


@pytest.fixture(scope="module")
def distilled(tmp_path_factory):
    root = tmp_path_factory.mktemp("distill")
    for obj in OBJECTS:
        teacher(["--object", obj, *COMMON, "--eval-hands", "allegro", "--iters", "2", "--no-record",
                 "--env", "episode_length=40",  # the student inherits it: short evaluations
                 "--run-dir", str(root / "teachers" / obj), "--results-dir", str(root / "results")])
    args = ["--objects", ",".join(OBJECTS), *COMMON, "--teacher-runs", str(root / "teachers"),
            "--experts", str(root / "no-experts.yaml"), "--run-dir", str(root / "student"),
            "--results-dir", str(root / "results"), "--eval-hands", "train"]
    first = distill([*args, "--iters", "2"])
    return root, args, first


def test_distillation_writes_student_eval_and_checkpoints(distilled):
    root, _, first = distilled
    record = json.loads(first["result_path"].read_text())
    assert record["kind"] == "student_eval"
    m = record["metrics"]
    assert m["objects"] == OBJECTS and m["iterations"] == 2 and m["samples"] == 2 * 16 * 8
    assert set(m["success"]) == {"allegro", "ability"} and all(0.0 <= v <= 1.0 for v in m["success"].values())
    assert set(m["success_per_object"]) == set(OBJECTS)
    assert set(m["teacher_success_per_object"]) == set(OBJECTS)  # the teacher -> student gap, same protocol
    ckpt = load_checkpoint(newest_checkpoint(root / "student", "student"))
    assert ckpt["iter"] == 1 and set(ckpt["infos"]["experts"]) == set(OBJECTS)


def test_distillation_resumes(distilled):
    root, args, _ = distilled
    saved = load_checkpoint(newest_checkpoint(root / "student", "student"))
    resumed = distill([*args, "--iters", "3", "--resume", "--no-teacher-eval", "--eval-hands", "allegro",
                       "--eval-rules", "forced_lift,consecutive"])
    m = resumed["metrics"]
    assert m["iterations"] == 3 and m["success_rule"] == "forced_lift"
    assert set(m["by_success_rule"]) == {"forced_lift", "consecutive"}
    assert m["by_success_rule"]["forced_lift"]["success"] == m["success"] and set(m["success"]) == {"allegro"}
    final = load_checkpoint(newest_checkpoint(root / "student", "student"))
    assert final["iter"] == saved["iter"] + 1
    step = lambda c: max(float(s["step"]) for s in c["optimizer_state_dict"]["state"].values())  # noqa: E731
    assert step(final) > step(saved)


def test_eval_scores_a_student_per_object(distilled):
    root, _, _ = distilled
    out = evaluate(["--ckpt", str(newest_checkpoint(root / "student", "student")), "--hands", "allegro",
                    "--envs-per-hand", "4", "--episodes", "4", "--device", "cpu", "--allow-standin-retarget",
                    "--results-dir", str(root / "results")])
    record = json.loads(out["result_path"].read_text())
    assert record["kind"] == "student_eval" and set(record["metrics"]["success_per_object"]) == set(OBJECTS)


def test_student_evaluation_that_skips_a_training_hand_is_an_error(distilled, monkeypatch):
    from crossdex.rl import train_student

    root, args, _ = distilled
    build = train_student.make_env

    def make_env(args, hands, *rest, **kwargs):
        if kwargs.get("evaluation") and hands == ["ability"]:
            raise CrossDexError("no retarget network for 'ability'")
        return build(args, hands, *rest, **kwargs)

    monkeypatch.setattr(train_student, "make_env", make_env)
    before = sorted((root / "results").glob("student_eval-*.json"))
    with pytest.raises(CrossDexError, match="evaluation failed for hand 'ability'"):
        distill([*args, "--iters", "1", "--resume", "--no-teacher-eval"])
    assert sorted((root / "results").glob("student_eval-*.json")) == before  # no result file without numbers


def test_objects_without_teacher_are_refused(distilled):
    root, _, _ = distilled
    with pytest.raises(ConfigError, match="no teacher for 031_spoon"):
        find_experts(["025_mug", "031_spoon"], registry=root / "no-experts.yaml", runs=root / "teachers")


def test_teacher_labels_are_the_clipped_actions_each_env_would_execute():
    from tensordict import TensorDict

    from crossdex.rl.experts import ExpertSet

    experts = ExpertSet.__new__(ExpertSet)  # two stand-in teachers: 3x and -0.5x their observation
    experts.actors = [lambda o: 3.0 * o["policy"], lambda o: -0.5 * o["policy"]]
    obs = TensorDict({"policy": torch.tensor([[0.2, 0.5], [0.2, 0.5], [4.0, -1.0]])}, batch_size=[3])
    labels = experts.actions(obs, torch.tensor([0, 1, 1]))
    torch.testing.assert_close(labels, torch.tensor([[0.6, 1.0], [-0.1, -0.25], [-1.0, 0.5]]))


def test_behaviour_cloning_fits_teacher_labels():
    """The student regresses fixed (observation, teacher action) pairs: the MSE falls by more than half."""
    from crossdex.rl.dagger import DaggerCfg, DaggerTrainer

    torch.manual_seed(0)
    net = StudentPolicy(21 + 64 * 3 + 15, 15, slice(21, 21 + 64 * 3), StudentCfg(head_hidden=(128, 128)))
    trainer = DaggerTrainer.__new__(DaggerTrainer)  # the update step alone, without an env
    trainer.student, trainer.device = net, torch.device("cpu")
    trainer.cfg = DaggerCfg(num_learning_epochs=1, minibatch_size=64)
    trainer.optimizer = torch.optim.Adam(net.parameters(), lr=1e-3)
    x = torch.randn(256, net.obs_dim)
    y = torch.tanh(x[:, :15] + x[:, 21:36])  # depends on proprioception and on the points
    before = torch.nn.functional.mse_loss(net(x), y).item()
    for _ in range(60):
        trainer._update(x, y)
    net.eval()
    assert torch.nn.functional.mse_loss(net(x), y).item() < 0.5 * before


@pytest.mark.parametrize("pool_before_mlp", [False, True])
def test_pointnet_is_invariant_to_point_order(pool_before_mlp):
    cfg = StudentCfg(pool_before_mlp=pool_before_mlp)
    net = StudentPolicy(21 + 512 * 3 + 15, 15, slice(21, 21 + 512 * 3), cfg).eval()
    x = torch.randn(3, net.obs_dim)
    points = x[:, 21:21 + 1536].reshape(3, 512, 3)
    shuffled = x.clone()
    shuffled[:, 21:21 + 1536] = points[:, torch.randperm(512)].reshape(3, -1)
    torch.testing.assert_close(net(x), net(shuffled))
    assert not torch.allclose(net(x), net(x + 0.1))
    with pytest.raises(ValueError, match="expects"):
        net(x[:, :-1])


def test_pooling_first_applies_the_fully_connected_layers_to_the_pooled_feature():
    """pool_before_mlp: the feature is the two layers of the max over points, not the max over the points' layers."""
    from crossdex.rl.student import PointNetEncoder, build_student

    torch.manual_seed(0)
    per_point, pooled = PointNetEncoder(StudentCfg()), PointNetEncoder(StudentCfg(pool_before_mlp=True))
    pooled.load_state_dict(per_point.state_dict())  # the same layers, in another order
    points = torch.randn(2, 64, 3)
    conv = per_point.conv(points.transpose(1, 2))
    torch.testing.assert_close(pooled(points), per_point.fc(conv.amax(dim=2)))
    torch.testing.assert_close(per_point(points), per_point.fc(conv.transpose(1, 2)).amax(dim=1))
    assert not torch.allclose(pooled(points), per_point(points))
    net = StudentPolicy(21 + 64 * 3, 15, slice(21, 21 + 64 * 3), StudentCfg(pool_before_mlp=True))
    assert build_student(net.spec()).encoder.pool_before_mlp  # checkpoints rebuild the layout
    old = net.spec()
    del old["cfg"]["pool_before_mlp"]  # a checkpoint from before the option: the per-point layout
    assert not build_student(old).encoder.pool_before_mlp


def test_a_bad_matmul_precision_is_refused():
    from crossdex.rl.dagger import load_dagger_cfg

    with pytest.raises(ConfigError, match="matmul_precision 'tf32' is not one of highest, high, medium"):
        load_dagger_cfg(matmul_precision="tf32")


def test_teachers_trained_in_different_envs_are_refused(distilled, tmp_path):
    from crossdex.rl.train_student import _env_settings

    root, _, _ = distilled
    mug, ball = (newest_checkpoint(root / "teachers" / o, "model") for o in OBJECTS)
    altered = load_checkpoint(ball)
    altered["infos"]["env"]["scene_cfg"]["hand_damping"] = 0.5
    torch.save(altered, tmp_path / "model_1.pt")
    assert _env_settings({OBJECTS[0]: mug, OBJECTS[1]: ball})[1]["hand_damping"] == 0.1
    with pytest.raises(ConfigError, match=r"054_softball .* was trained with scene.hand_damping = 0.5, the teacher "
                                          r"of 025_mug with 0.1"):
        _env_settings({OBJECTS[0]: mug, OBJECTS[1]: tmp_path / "model_1.pt"})


def test_an_object_without_a_run_falls_back_to_the_shipped_teacher(tmp_path):
    found = find_experts(["025_mug"], registry=tmp_path / "no-experts.yaml", runs=tmp_path / "teachers")
    assert found == {"025_mug": REPO_ROOT / "models" / "teacher-025_mug.pt"}
