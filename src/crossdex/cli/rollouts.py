"""The options of the subcommands that roll a checkpoint out for a diagnosis (``fall-report``, ``approach-report``)."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from crossdex.cli.common import default_device, from_args, usage_errors
from crossdex.rl.rollout_report import Rollout, RolloutSettings, open_rollout


def add_rollout_args(p: argparse.ArgumentParser, envs_per_hand: int) -> None:
    """``--ckpt --hands --envs-per-hand --steps --device --seed --allow-standin-retarget --results-dir``."""
    p.add_argument("--ckpt", type=Path, required=True)
    p.add_argument("--hands", default=None, help="comma-separated (default: the checkpoint's training hands)")
    p.add_argument("--envs-per-hand", type=int, default=envs_per_hand)
    p.add_argument("--steps", type=int, default=300, help="control steps from a reset of every env")
    p.add_argument("--device", default=default_device())
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--allow-standin-retarget", action="store_true", help="no trained retarget nets (tests)")
    p.add_argument("--results-dir", type=Path, default=None)


def rollout_settings(args: argparse.Namespace) -> RolloutSettings:
    return from_args(RolloutSettings, args)


def rollout(s: RolloutSettings, **env_keys: Any) -> Rollout:
    """:func:`open_rollout`, its errors usage errors."""
    with usage_errors():
        return open_rollout(s, **env_keys)
