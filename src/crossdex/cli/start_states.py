"""Capture episode start states for ``start_state_fraction``: each hand closed around the object by the scripted grasp.

Runs the approach and closing phases of ``crossdex.grasps.scripted`` with the env's reset noise (object xy,
mount offset), ``--copies`` envs per set-back and hand, ``--rounds`` times, and keeps the states whose fingertips and
palm are near the object while it still rests on the table (``crossdex.grasps.capture``); ``--stages
pregrasp,grasp`` also keeps the open hand at grasp height, before it closes, and ``reach,approach`` the open hand on
the arm's way from the rest pose (a reverse curriculum). Writes
``<cache>/start_states/<object>/<hand>.npz``; then train with, e.g., ``--env start_state_fraction=0.5``.

    crossdex start-states --object 025_mug --hands shadow,allegro,svh,ability
    crossdex start-states --object 006_mustard_bottle --approach side   # a tall object
"""

from __future__ import annotations

import argparse

from crossdex.cli.common import UsageError
from crossdex.cli.grasps import add_grasp_args, grasp_args
from crossdex.envs.start_states import parse_stages
from crossdex.grasps.capture import capture_start_states


def add_arguments(p: argparse.ArgumentParser) -> None:
    add_grasp_args(p, copies=8)
    p.add_argument("--rounds", type=int, default=1, help="captures from fresh resets")
    p.add_argument("--stages", default="grasp",
                   help="comma-separated: grasp (hand closed around the object), pregrasp (open, at grasp height), "
                        "approach (open, 13 cm over the object), reach (a quarter of the way from the rest pose)")


def run(args: argparse.Namespace) -> dict[str, int]:
    hands, _, scene = grasp_args(args)
    if args.rounds < 1:
        raise UsageError(f"--rounds {args.rounds} must be at least 1")
    try:
        stages = parse_stages(args.stages)
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    return capture_start_states(args.object, hands, scene, args.set_backs, args.copies, args.rounds, stages,
                                args.approach, args.hand_pose, args.device, args.allow_standin_retarget)
