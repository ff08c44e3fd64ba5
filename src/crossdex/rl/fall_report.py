"""Where and how do a policy's objects fall off the table? Each hand's falls of a deterministic (optionally noisy)
rollout of a checkpoint: how many of the episodes, on which step, which way the object was moved (world frame: the
arm base sits at x = -0.5, over the table's near edge) and how high it had been lifted before."""

from __future__ import annotations

import statistics
import time

import torch

from crossdex.rl.evaluate import Fall, rollout_falls
from crossdex.rl.rollout_report import Rollout, RolloutSettings, report_per_hand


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


def fall_report(s: RolloutSettings, run: Rollout, noise: float = 0.0) -> dict:
    """Roll ``run``'s policy out for ``s.steps`` steps with Gaussian action noise of std ``noise``, and write a
    ``fall_report`` result of each hand's falls; returns its metrics."""
    t0 = time.time()
    generator = torch.Generator(device=s.device).manual_seed(s.seed)

    def policy(obs):
        actions = run.policy(obs)
        return actions + noise * torch.randn(actions.shape, generator=generator, device=actions.device)

    falls, ended = rollout_falls(run.env, policy, s.steps)
    per_hand = {h: summarize([f for f in falls if f.hand == h], ended[h]) for h in ended}
    return report_per_hand("fall_report", s, run, per_hand, t0, noise=noise)
