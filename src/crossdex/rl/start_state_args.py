"""The start-state options the learning CLIs share (distillation, finetuning; not in the paper).

``--start-state-fraction`` starts that share of the training resets from the object's captured states (the teachers'
curriculum, ``tools/capture_start_states.py``); ``--eval-from-start-states`` scores the final evaluation from the
captured ``pregrasp,grasp`` states (or ``--start-stages``) instead of the rest pose, a diagnostic whose result JSON
is a ``grasp_start_eval`` (kept out of the tables). Start states are captured per hand and object; over several
objects each world starts from the states of the object it holds.
"""

from __future__ import annotations

import argparse
from typing import Any

from crossdex.envs.start_states import EVAL_STAGES, parse_stages


def add_start_state_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--start-state-fraction", type=float, default=0.0,
                   help="share of the training resets that start from a captured state of the object (a curriculum)")
    p.add_argument("--start-stages", default=None,
                   help="stages of those states, comma-separated: reach, approach, pregrasp, grasp (default: all in "
                        "training; pregrasp,grasp with --eval-from-start-states)")
    p.add_argument("--eval-from-start-states", action="store_true",
                   help="the final evaluation starts every episode from a captured state (a diagnostic)")


def parse_start_state_args(p: argparse.ArgumentParser, args: argparse.Namespace) -> None:
    """Turn ``args.start_stages`` into a tuple of stage names (a usage error for a bad one)."""
    try:
        args.start_stages = None if args.start_stages is None else parse_stages(args.start_stages)
    except ValueError as exc:
        p.error(f"--start-stages: {exc}")


def start_state_settings(args: argparse.Namespace, evaluation: bool) -> dict[str, Any]:
    """The env's ``start_state_fraction`` and ``start_state_stages``: the training env's from the flags; an
    evaluation env's from captured states only with ``--eval-from-start-states``."""
    if evaluation:
        on = args.eval_from_start_states
        return {"start_state_fraction": 1.0 if on else 0.0,
                "start_state_stages": (args.start_stages or EVAL_STAGES) if on else None}
    return {"start_state_fraction": args.start_state_fraction, "start_state_stages": args.start_stages}


def start_state_config(args: argparse.Namespace) -> dict[str, Any]:
    """What a result JSON's config records of these flags."""
    return {"start_state_fraction": args.start_state_fraction,
            "start_state_stages": None if args.start_stages is None else list(args.start_stages),
            "from_start_states": args.eval_from_start_states}


def result_name(args: argparse.Namespace, kind: str, what: str, tool: str) -> tuple[str, str]:
    """``(kind, what)`` of a run's result JSON: ``(kind, what)``, or with ``--eval-from-start-states`` a
    ``grasp_start_eval`` named ``<tool>-<what>`` (kept out of the tables)."""
    return ("grasp_start_eval", f"{tool}-{what}") if args.eval_from_start_states else (kind, what)
