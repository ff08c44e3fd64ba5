"""The episode count of an evaluation and its progress lines."""

from __future__ import annotations

import re

import torch

from crossdex.envs import GraspEnv, load_env_cfg
from crossdex.rl import evaluate
from crossdex.rl.evaluate import FULL_EPISODES, evaluation_episodes, rollout_counts


def test_episodes_given_are_kept_and_the_default_scales_down_on_the_cpu():
    assert evaluation_episodes(7, "cpu", 4) == 7
    assert evaluation_episodes(None, "cuda:0", 4) == FULL_EPISODES == 512
    assert evaluation_episodes(None, "cpu", 4) == 16  # max(16, 2 x envs per hand)
    assert evaluation_episodes(None, "cpu", 32) == 64
    assert evaluation_episodes(None, "cpu", 4096) == FULL_EPISODES  # never more than on CUDA


def test_rollout_prints_its_plan_and_progress_with_an_eta(capsys, monkeypatch):
    env = GraspEnv(load_env_cfg(num_envs=2, hands=["allegro"], objects=["box"], allow_standin_retarget=True,
                                device="cpu", episode_length=4))
    monkeypatch.setattr(evaluate, "PROGRESS_SECONDS", 0.0)  # a line every step
    counts = rollout_counts(env, lambda obs: torch.zeros(env.num_envs, env.num_actions), 4)
    env.close()
    assert int(counts.finished.sum()) == 4
    lines = [line for line in capsys.readouterr().out.splitlines() if line.startswith("[eval")]
    assert lines[0] == ("[eval allegro] 4 episodes per hand, rule consecutive, 30-step criterion: "
                        "4 episodes on 2 envs")
    assert any(re.match(r"\[eval allegro\] 2/4 episodes, \d+ s, ETA \d+ s$", line) for line in lines)
    assert lines[-1].startswith("[eval allegro] 4/4 episodes, ")
