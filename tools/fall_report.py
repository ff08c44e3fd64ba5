"""Where and how do a policy's objects fall off the table? Runs a checkpoint with its saved env settings and
reports each hand's falls: how many of the episodes, on which step, which way the object was moved (world frame:
the arm base sits at x = -0.5, over the table's near edge) and how high it had been lifted before.

    python tools/fall_report.py --ckpt runs/<run>/model_<iter>.pt --envs-per-hand 32 --steps 300

``--noise`` adds Gaussian action noise of that std to the deterministic actions (the training policy's
exploration is about 0.8). Writes ``docs/results/fall_report-<object>-<date>.json``.
"""

from __future__ import annotations

import argparse
import statistics
import time

import torch

import crossdex  # noqa: F401  (first: it picks the headless GL backend before mujoco is imported)
from crossdex.errors import run_command
from crossdex.rl.evaluate import Fall, rollout_falls
from crossdex.rl.rollout_cli import add_rollout_args, report_per_hand, rollout_inputs


def summarize(falls: list[Fall], ended: int) -> dict:
    """One hand's falls: count, share of the ended episodes, median step, mean displacement, and lifts."""
    out: dict = {"episodes_ended": ended, "falls": len(falls),
                 "fall_share": round(len(falls) / ended, 3) if ended else None}
    if falls:
        out.update({
            "median_step": statistics.median(f.step for f in falls),
            "mean_displacement_xy": [round(statistics.fmean(f.displacement[k] for f in falls), 3) for k in (0, 1)],
            "towards_arm_base": round(sum(f.displacement[0] < 0 for f in falls) / len(falls), 3),
            "median_highest_height": round(statistics.median(f.highest_height for f in falls), 3),
            "lifted_over_0.4": sum(f.highest_height > 0.4 for f in falls),
        })
    return out


def main(argv: list[str] | None = None) -> dict:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    add_rollout_args(p, envs_per_hand=32)
    p.add_argument("--noise", type=float, default=0.0, help="std of Gaussian noise added to the actions")
    args = p.parse_args(argv)
    t0 = time.time()
    ckpt, hands, env, deterministic = rollout_inputs(p, args)
    generator = torch.Generator(device=args.device).manual_seed(args.seed)

    def policy(obs):
        actions = deterministic(obs)
        return actions + args.noise * torch.randn(actions.shape, generator=generator, device=actions.device)

    falls, ended = rollout_falls(env, policy, args.steps)
    per_hand = {h: summarize([f for f in falls if f.hand == h], ended[h]) for h in ended}
    return report_per_hand("fall_report", args, ckpt, env, hands, per_hand, t0, noise=args.noise)


if __name__ == "__main__":
    run_command(main)
