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
from pathlib import Path

import torch

import crossdex  # noqa: F401  (first: it picks the headless GL backend before mujoco is imported)
from crossdex.errors import CrossDexError
from crossdex.hands import resolve_hands
from crossdex.results import write_result
from crossdex.rl.checkpoint import load_checkpoint
from crossdex.rl.env_settings import checkpoint_env, env_from_settings, saved_env_settings
from crossdex.rl.eval_cli import policy_from_checkpoint
from crossdex.rl.evaluate import Fall, rollout_falls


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
    p.add_argument("--ckpt", type=Path, required=True)
    p.add_argument("--hands", default=None, help="comma-separated (default: the checkpoint's training hands)")
    p.add_argument("--envs-per-hand", type=int, default=32)
    p.add_argument("--steps", type=int, default=300, help="control steps from a reset of every env")
    p.add_argument("--noise", type=float, default=0.0, help="std of Gaussian noise added to the actions")
    p.add_argument("--device", default="cuda:0" if torch.cuda.is_available() else "cpu")
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--results-dir", type=Path, default=None)
    args = p.parse_args(argv)
    t0 = time.time()
    try:
        ckpt = load_checkpoint(args.ckpt, map_location=args.device)
        saved = checkpoint_env(ckpt, args.ckpt)
        hands = resolve_hands(args.hands) if args.hands else list(saved["hands"])
        env = env_from_settings(saved_env_settings(saved), num_envs=args.envs_per_hand * len(hands), hands=hands,
                                objects=list(saved["objects"])[:1], device=args.device, seed=args.seed)
    except CrossDexError as exc:
        p.error(str(exc))
    deterministic = policy_from_checkpoint(ckpt, env, args.device)
    generator = torch.Generator(device=args.device).manual_seed(args.seed)

    def policy(obs):
        actions = deterministic(obs)
        return actions + args.noise * torch.randn(actions.shape, generator=generator, device=actions.device)

    falls, ended = rollout_falls(env, policy, args.steps)
    per_hand = {h: summarize([f for f in falls if f.hand == h], ended[h]) for h in ended}
    for h, r in per_hand.items():
        print(f"{h:>8}: {r}")
    metrics = {"object": env.cfg.objects[0], "iteration": int(ckpt.get("iter", -1)), "per_hand": per_hand}
    config = {"ckpt": str(args.ckpt), "hands": hands, "envs_per_hand": args.envs_per_hand, "steps": args.steps,
              "noise": args.noise, "seed": args.seed}
    path = write_result("fall_report", env.cfg.objects[0], metrics, config, device=args.device,
                        wall_s=time.time() - t0, out_dir=args.results_dir)
    print(f"result: {path}")
    return metrics


if __name__ == "__main__":
    main()
