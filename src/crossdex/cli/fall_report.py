"""Where and how do a policy's objects fall off the table? Runs a checkpoint with its saved env settings and
reports each hand's falls: how many of the episodes, on which step, which way the object was moved (world frame:
the arm base sits at x = -0.5, over the table's near edge) and how high it had been lifted before.

    crossdex fall-report --ckpt runs/<run>/model_<iter>.pt --envs-per-hand 32 --steps 300

``--noise`` adds Gaussian action noise of that std to the deterministic actions (the training policy's
exploration is about 0.8). Writes ``docs/results/fall_report-<object>-<date>.json``.
"""

from __future__ import annotations

import argparse

from crossdex.cli.rollouts import add_rollout_args, rollout, rollout_settings
from crossdex.rl.fall_report import fall_report


def add_arguments(p: argparse.ArgumentParser) -> None:
    add_rollout_args(p, envs_per_hand=32)
    p.add_argument("--noise", type=float, default=0.0, help="std of Gaussian noise added to the actions")


def run(args: argparse.Namespace) -> dict:
    s = rollout_settings(args)
    return fall_report(s, rollout(s), args.noise)
