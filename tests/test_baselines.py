"""The paper's methods and ablation knobs: the override table, method inference, and one PPO iteration per method."""

from __future__ import annotations

import pytest
import torch

from crossdex.errors import ConfigError, UnknownNameError
from crossdex.hands.slots import LABEL_WIDTH, MAX_HAND_DOF
from crossdex.rl.baselines import (
    ablation_values,
    env_overrides,
    infer_method,
    method_names,
    method_env_overrides,
    method_overrides,
)

HANDS = ["allegro", "ability"]


def _env(**overrides):
    from crossdex.envs import GraspEnv, load_env_cfg

    return GraspEnv(load_env_cfg(num_envs=8, hands=HANDS, objects=["box"], device="cpu", allow_standin_retarget=True,
                                 **overrides))


def test_methods_are_the_papers():
    assert method_names() == ["crossdex", "mt_raw_oa", "mt_raw_a", "mt_raw_o"]
    assert method_overrides("crossdex") == {"action_mode": "eigengrasp", "obs_hand_dof": False,
                                            "obs_embodiment_label": False}
    assert method_overrides("mt_raw_oa") == {"action_mode": "raw", "obs_hand_dof": True, "obs_embodiment_label": True}
    assert method_overrides("mt_raw_a")["action_mode"] == "raw" and not method_overrides("mt_raw_a")["obs_hand_dof"]
    assert method_overrides("mt_raw_o") == {"action_mode": "eigengrasp", "obs_hand_dof": True,
                                            "obs_embodiment_label": True}
    with pytest.raises(UnknownNameError, match="unknown method 'mt_raw'; valid: crossdex, mt_raw_a"):
        method_overrides("mt_raw")


def test_ablation_knobs():
    assert env_overrides("crossdex", objective="vector")["retarget_objective"] == "vector"
    for k in (1, 3, 9, 18, 36, 45):
        assert env_overrides(k=k)["num_eigengrasps"] == k
    assert env_overrides(mount_randomization="off")["mount_noise_std"] == 0.0
    assert "mount_noise_std" not in env_overrides(mount_randomization="on")
    assert env_overrides(embodiment_obs="on")["obs_embodiment_label"] is True
    assert env_overrides("mt_raw_oa", embodiment_obs=False)["obs_embodiment_label"] is False
    assert env_overrides(mount_obs="on")["obs_mount_offset"] is True
    with pytest.raises(UnknownNameError, match="unknown k value '7'"):
        env_overrides(k=7)
    with pytest.raises(UnknownNameError, match="unknown objective value 'dexpilott'; valid: dexpilot, position"):
        env_overrides(objective="dexpilott")
    with pytest.raises(UnknownNameError, match="unknown ablation 'noise'"):
        env_overrides(noise="off")


def test_methods_and_ablations_are_recovered_from_settings():
    for name in method_names():
        assert infer_method(method_overrides(name)) == name
        assert infer_method(env_overrides(name, objective="position", mount_randomization="off")) == name
    assert infer_method({}) == "crossdex"  # cfg/env.yaml's defaults are CrossDex
    assert infer_method({"action_mode": "raw"}) == "mt_raw_a"
    assert infer_method(env_overrides("crossdex", embodiment_obs="on")) == "crossdex"
    values = ablation_values(env_overrides("crossdex", objective="vector", k=3, mount_randomization="off"))
    assert values == {"objective": "vector", "k": "3", "mount_randomization": "off", "mount_obs": "off",
                      "embodiment_obs": "off"}
    assert ablation_values({})["mount_randomization"] == "on"


def test_method_flags():
    from crossdex.cli import parse
    from crossdex.cli.common import ablations

    def overrides(argv: list[str]) -> tuple[str, dict]:
        args, _ = parse(["teacher", "--object", "box", *argv])
        return method_env_overrides(args.method, args.action_mode, ablations(args))

    assert overrides([]) == ("crossdex", method_overrides("crossdex"))
    assert overrides(["--action-mode", "raw"])[0] == "mt_raw_a"
    method, over = overrides(["--method", "mt_raw_o", "--k", "18", "--mount-randomization", "off"])
    assert method == "mt_raw_o" and over["num_eigengrasps"] == 18 and over["mount_noise_std"] == 0.0
    with pytest.raises(ConfigError, match="contradicts --method crossdex"):
        overrides(["--method", "crossdex", "--action-mode", "raw"])
    with pytest.raises(SystemExit):
        overrides(["--objective", "nope"])


@pytest.mark.parametrize("method", method_names())
def test_every_method_builds_an_env_and_trains_one_iteration(method):
    from crossdex.rl.config import load_train_cfg
    from crossdex.rl.runner import CrossDexRunner

    over = method_overrides(method)
    env = _env(**over)
    k = env.cfg.num_eigengrasps
    num_actions = 6 + (k if over["action_mode"] == "eigengrasp" else MAX_HAND_DOF)
    extra = MAX_HAND_DOF * over["obs_hand_dof"] + LABEL_WIDTH * over["obs_embodiment_label"]
    assert env.num_actions == num_actions
    assert env.get_observations()["policy"].shape == (8, 6 + 15 + 7 + num_actions + extra)
    if over["obs_embodiment_label"]:  # the label tells the two hands apart
        label = env.get_observations()["policy"][:, -LABEL_WIDTH:]
        assert not torch.equal(label[0], label[-1])
    torch.manual_seed(0)
    runner = CrossDexRunner(env, load_train_cfg(8), log_dir=None, device="cpu")
    before = {k: v.clone() for k, v in runner.alg.actor.state_dict().items()}
    runner.learn(1)
    assert runner.current_learning_iteration == 0
    after = runner.alg.actor.state_dict()
    assert any(not torch.equal(before[k], after[k]) for k in before)


def test_mount_randomization_off_keeps_the_mount_in_place():
    on, off = _env(**env_overrides(mount_obs="on")), _env(**env_overrides(mount_obs="on", mount_randomization="off"))
    assert on.mount_offset.abs().max() > 0 and off.mount_offset.abs().max() == 0
    assert torch.equal(off.get_observations()["policy"][:, -3:], torch.zeros(8, 3))
