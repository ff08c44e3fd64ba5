"""What every training run's settings hold (teacher, distillation, finetuning)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path


@dataclass(frozen=True, kw_only=True)
class RunSettings:
    """Device and seed, the run folder (None: the run's default under runs/) and whether to resume from its newest
    checkpoint, the training time limits (minutes; a Unix time to stop by), the checkpoint interval (None:
    cfg/ppo.yaml's), the final evaluation's episodes and envs per hand (None: the run's defaults), stand-in
    retarget nets (tests) and the results folder (None: runs/results)."""

    device: str = "cpu"
    seed: int = 0
    run_dir: Path | None = None
    resume: bool = False
    time_limit: float | None = None
    stop_at: float | None = None
    save_interval: int | None = None
    eval_episodes: int | None = None
    eval_envs: int | None = None
    allow_standin_retarget: bool = False
    results_dir: Path | None = None
