"""What the rollout diagnoses of a checkpoint share (``crossdex fall-report``, ``crossdex approach-report``): their
settings, the checkpoint, env and deterministic policy they name, and their per-hand result JSON."""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

from crossdex.envs import GraspEnv
from crossdex.errors import ConfigError
from crossdex.hands import resolve_hands
from crossdex.results import write_result
from crossdex.rl.checkpoint import load_checkpoint
from crossdex.rl.env_settings import checkpoint_env, env_from_settings, saved_env_settings
from crossdex.rl.checkpoint_eval import policy_from_checkpoint


@dataclass(frozen=True)
class RolloutSettings:
    """The checkpoint, hands (None: its training hands), envs per hand, control steps from a reset of every env,
    device, seed and where the result goes."""

    ckpt: Path
    hands: str | None = None
    envs_per_hand: int = 8
    steps: int = 300
    device: str = "cpu"
    seed: int = 1
    allow_standin_retarget: bool = False
    results_dir: Path | None = None


@dataclass
class Rollout:
    """What :func:`open_rollout` found: the checkpoint, the hands, their env and the deterministic policy."""

    ckpt: dict
    hands: list[str]
    env: GraspEnv
    policy: Callable


def open_rollout(s: RolloutSettings, **env_keys: Any) -> Rollout:
    """The checkpoint, hands, env (the checkpoint's settings, its first object, ``env_keys`` on top) and
    deterministic policy of ``s``; bad settings raise :class:`CrossDexError`."""
    if s.envs_per_hand < 1 or s.steps < 1:
        raise ConfigError(f"--envs-per-hand {s.envs_per_hand} and --steps {s.steps} must be at least 1")
    ckpt = load_checkpoint(s.ckpt, map_location=s.device)
    saved = checkpoint_env(ckpt, s.ckpt)
    hands = resolve_hands(s.hands) if s.hands else list(saved["hands"])
    env = env_from_settings(saved_env_settings(saved), num_envs=s.envs_per_hand * len(hands), hands=hands,
                            objects=list(saved["objects"])[:1], device=s.device, seed=s.seed,
                            allow_standin_retarget=s.allow_standin_retarget, **env_keys)
    return Rollout(ckpt, hands, env, policy_from_checkpoint(ckpt, env, s.device))


def report_per_hand(kind: str, s: RolloutSettings, run: Rollout, per_hand: dict[str, dict], t0: float,
                    **config: Any) -> dict:
    """Print ``per_hand``, write it as a ``kind`` result (object, iteration, per-hand figures; the rollout settings
    and ``config`` as its config) and return the metrics."""
    for h, r in per_hand.items():
        print(f"{h:>8}: {r}")
    obj = run.env.cfg.objects[0]
    metrics = {"object": obj, "iteration": int(run.ckpt.get("iter", -1)), "per_hand": per_hand}
    cfg = {"ckpt": str(s.ckpt), "hands": run.hands, "envs_per_hand": s.envs_per_hand, "steps": s.steps,
           "seed": s.seed, **config}
    path = write_result(kind, obj, metrics, cfg, device=s.device, wall_s=time.time() - t0, out_dir=s.results_dir)
    print(f"result: {path}")
    return metrics
