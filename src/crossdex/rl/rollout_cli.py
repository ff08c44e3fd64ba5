"""Shared command line of the tools that roll a checkpoint out for a diagnosis (``tools/fall_report.py``,
``tools/approach_report.py``): the options, and the checkpoint, env and deterministic policy they name."""

from __future__ import annotations

import argparse
import time
from pathlib import Path
from typing import Any, Callable

import torch

from crossdex.envs import GraspEnv
from crossdex.errors import CrossDexError
from crossdex.hands import resolve_hands
from crossdex.results import write_result
from crossdex.rl.checkpoint import load_checkpoint
from crossdex.rl.env_settings import checkpoint_env, env_from_settings, saved_env_settings
from crossdex.rl.eval_cli import policy_from_checkpoint


def add_rollout_args(p: argparse.ArgumentParser, envs_per_hand: int) -> None:
    """``--ckpt --hands --envs-per-hand --steps --device --seed --allow-standin-retarget --results-dir``."""
    p.add_argument("--ckpt", type=Path, required=True)
    p.add_argument("--hands", default=None, help="comma-separated (default: the checkpoint's training hands)")
    p.add_argument("--envs-per-hand", type=int, default=envs_per_hand)
    p.add_argument("--steps", type=int, default=300, help="control steps from a reset of every env")
    p.add_argument("--device", default="cuda:0" if torch.cuda.is_available() else "cpu")
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--allow-standin-retarget", action="store_true", help="no trained retarget nets (tests)")
    p.add_argument("--results-dir", type=Path, default=None)


def rollout_inputs(p: argparse.ArgumentParser, args: argparse.Namespace, **env_keys: Any
                   ) -> tuple[dict, list[str], GraspEnv, Callable]:
    """The checkpoint, hands, env (the checkpoint's settings, its first object, ``env_keys`` on top) and
    deterministic policy of :func:`add_rollout_args`'s options; bad input ends the tool with one usage line."""
    if args.envs_per_hand < 1 or args.steps < 1:
        p.error(f"--envs-per-hand {args.envs_per_hand} and --steps {args.steps} must be at least 1")
    try:
        ckpt = load_checkpoint(args.ckpt, map_location=args.device)
        saved = checkpoint_env(ckpt, args.ckpt)
        hands = resolve_hands(args.hands) if args.hands else list(saved["hands"])
        env = env_from_settings(saved_env_settings(saved), num_envs=args.envs_per_hand * len(hands), hands=hands,
                                objects=list(saved["objects"])[:1], device=args.device, seed=args.seed,
                                allow_standin_retarget=args.allow_standin_retarget, **env_keys)
    except CrossDexError as exc:
        p.error(str(exc))
    return ckpt, hands, env, policy_from_checkpoint(ckpt, env, args.device)


def report_per_hand(kind: str, args: argparse.Namespace, ckpt: dict, env: GraspEnv, hands: list[str],
                    per_hand: dict[str, dict], t0: float, **config: Any) -> dict:
    """Print ``per_hand``, write it as a ``kind`` result (object, iteration, per-hand figures; the rollout options
    and ``config`` as its config) and return the metrics."""
    for h, r in per_hand.items():
        print(f"{h:>8}: {r}")
    metrics = {"object": env.cfg.objects[0], "iteration": int(ckpt.get("iter", -1)), "per_hand": per_hand}
    cfg = {"ckpt": str(args.ckpt), "hands": hands, "envs_per_hand": args.envs_per_hand, "steps": args.steps,
           "seed": args.seed, **config}
    path = write_result(kind, env.cfg.objects[0], metrics, cfg, device=args.device, wall_s=time.time() - t0,
                        out_dir=args.results_dir)
    print(f"result: {path}")
    return metrics
