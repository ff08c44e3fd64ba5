"""A three-finger hand (Allegro without its ring finger) end to end on the CPU: its retarget net (a tiny one),
its scene, a batch with a four- and a five-finger hand, and a zero-shot evaluation of a checkpoint trained without it;
then the registry, scene, env and tables tests with it registered."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest
import torch
from conftest import command
from synthetic_hand import THREE_FINGER, THREE_FINGER_SLOT, registry_with_three_finger_hand

from crossdex.envs import GraspEnv, load_env_cfg
from crossdex.hands import load_hand, registry
from crossdex.hands.slots import LABEL_WIDTH
from crossdex.retarget.network import find_retarget_net, load_retarget_net
from crossdex.scene.builder import build_scene_spec

pytestmark = pytest.mark.slow
BATCH = ["allegro", THREE_FINGER, "inspire"]  # four, three and five fingers


@pytest.fixture(scope="module")
def three_finger(tmp_path_factory):
    """The three-finger hand registered, with a build cache of its own holding its tiny retarget net."""
    root = tmp_path_factory.mktemp("three_finger")
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(registry, "HANDS_DIR", registry_with_three_finger_hand(root))
        mp.setenv("CROSSDEX_CACHE", str(root / "cache"))
        assert command("retarget")(["--hand", THREE_FINGER, "--samples", "200", "--epochs", "3", "--no-result"]) == 0
        yield root


def _env(hands: list[str], **overrides) -> GraspEnv:
    return GraspEnv(load_env_cfg(num_envs=2 * len(hands), hands=hands, objects=["box"], device="cpu",
                                 obs_embodiment_label=True, **overrides))


def test_its_retarget_net_is_trained_and_found(three_finger):
    choice = find_retarget_net(THREE_FINGER, 9, "dexpilot")
    assert choice.weights is not None and choice.weights.is_relative_to(three_finger / "cache")
    card = json.loads(choice.weights.with_suffix(".json").read_text())
    assert card["samples"] == 200 and card["fingertip_err_mm"] > 0
    net = load_retarget_net(THREE_FINGER)
    assert net(torch.zeros(4, 45)).shape == (4, load_hand(THREE_FINGER).num_dof)


def test_its_scene_has_three_tip_sites_and_its_actuators(three_finger):
    spec, info = build_scene_spec(THREE_FINGER, "box")
    m = spec.compile()
    assert info.tip_sites == ("tip_thumb", "tip_index", "tip_middle")
    assert m.nu == 6 + 12 and all(m.site(s).id >= 0 for s in info.tip_sites)


def test_a_batch_of_three_four_and_five_fingers_steps_with_one_observation_width(three_finger):
    env = _env(BATCH)
    obs = env.get_observations()["policy"]
    assert obs.shape == (6, 6 + 15 + 7 + env.num_actions + LABEL_WIDTH)
    assert env.embodiment_label.argmax(-1).tolist() == [1, 1, THREE_FINGER_SLOT, THREE_FINGER_SLOT, 2, 2]
    tips = obs[:, 9:21].reshape(6, 4, 3)  # thumb, index, middle, ring slots after the arm (6) and the palm (3)
    torch.testing.assert_close(tips[2:4, 3], tips[2:4, 2])  # the ring slot repeats the three-finger hand's middle
    assert not torch.allclose(tips[:2, 3], tips[:2, 2])
    for _ in range(3):
        obs, reward, _, _ = env.step(torch.rand(env.num_envs, env.num_actions) * 2 - 1)
    assert torch.isfinite(obs["policy"]).all() and torch.isfinite(reward).all()
    env.close()


def test_a_checkpoint_trained_without_it_is_evaluated_on_it_zero_shot(three_finger, tmp_path):
    from crossdex.rl.config import load_train_cfg
    from crossdex.rl.runner import CrossDexRunner

    env = _env(["allegro", "inspire"])
    runner = CrossDexRunner(env, load_train_cfg(env.num_envs), log_dir=None, device="cpu")
    runner.save(str(tmp_path / "model_0.pt"))
    env.close()
    out = command("eval")(["--ckpt", str(tmp_path / "model_0.pt"), "--hands", THREE_FINGER, "--envs-per-hand", "4",
                     "--episodes", "4", "--device", "cpu", "--results-dir", str(tmp_path)])
    m = out["metrics"]
    assert set(m["success"]) == {THREE_FINGER} and 0.0 <= m["success"][THREE_FINGER] <= 1.0
    assert m["train_hands"] == ["allegro", "inspire"] and m["not_evaluated"] == {}


def test_the_registry_scene_env_and_tables_tests_pass_with_it_registered(three_finger):
    """The suite's hand lists come from the registry: with one more hand (through ``CROSSDEX_HANDS``) they still
    pass, the hand-parametrized ones on it too."""
    tests = Path(__file__).parent
    env = {**os.environ, "CROSSDEX_HANDS": str(registry.HANDS_DIR), "CROSSDEX_CACHE": str(three_finger / "cache")}
    env_tests = [f"{tests / 'test_env.py'}::{t}" for t in ("test_shapes_dtypes_and_finite_values",
                                                              "test_bad_config_key_is_rejected")]
    for args in ([tests / "test_registry.py", tests / "test_tables.py", *env_tests],
                 [tests / "test_scene.py", "-k", f"{THREE_FINGER} or unknown_hand"]):
        run = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", *map(str, args)],
                             capture_output=True, text=True, timeout=600, env=env)
        assert run.returncode == 0, run.stdout[-3000:]
        passed = re.search(r"(\d+) passed", run.stdout)
        assert passed and int(passed.group(1)) >= 5, run.stdout[-500:]
