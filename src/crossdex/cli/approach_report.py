"""How far does a policy get towards a grasp? Runs a checkpoint deterministically from the rest pose (or from the
captured start states) and reports per hand: how close the fingertips and the palm came to the object, for how
many steps they were "near" (the reward's r_height condition), how high the object went, where the palm was
at ``--pose-step`` (offset from the object's centre, world frame, and the palm normal's z: -1 is facing down) and
how far the fingers had closed (the actuated joints projected on the scripted grasp's open -> closed motion:
0 open, 1 the closed power grasp; its mean while near and its highest), and how freely the arm can move the palm at
the start and at ``--pose-step`` (the smallest singular value of the palm's linear Jacobian, m per rad: small near
a singular pose, as the stretched-out rest pose is).

``--script-finish STEP`` asks whether the policy's own approach is graspable: from control step STEP the script
takes over each env where the policy left it, closes the hand (the power grasp, the arm held) and lifts the palm
straight up by the height the object still needs, and the report adds each hand's success and highest H.

    crossdex approach-report --ckpt runs/<run>/model_<iter>.pt --envs-per-hand 8 --steps 300

Each env is followed until its first episode ends. Writes ``docs/results/approach_report-<object>-<date>.json``.
"""

from __future__ import annotations

import argparse

from crossdex.cli.common import usage_errors
from crossdex.cli.rollouts import add_rollout_args, rollout, rollout_settings
from crossdex.envs.start_states import start_stages_option
from crossdex.rl.approach_report import approach_report, check_finish_step


def add_arguments(p: argparse.ArgumentParser) -> None:
    add_rollout_args(p, envs_per_hand=8)
    p.add_argument("--pose-step", type=int, default=100, help="the step at which the palm pose is reported")
    p.add_argument("--from-start-states", action="store_true", help="start from the captured start states")
    p.add_argument("--start-stages", default=None,
                   help="with --from-start-states: the captured stages to start from (comma-separated; reach, "
                        "approach, pregrasp, grasp; default pregrasp,grasp)")
    p.add_argument("--script-finish", type=int, default=None, metavar="STEP",
                   help="from this step the script closes the hand where the policy left it and lifts")


def run(args: argparse.Namespace) -> dict:
    with usage_errors(ValueError):
        check_finish_step(args.steps, args.pose_step, args.script_finish)
        stages = start_stages_option(args.start_stages, args.from_start_states)
    s = rollout_settings(args)
    run = rollout(s, start_state_fraction=1.0 if args.from_start_states else 0.0, start_state_stages=stages)
    return approach_report(s, run, args.pose_step, args.script_finish, stages)
