"""Can each hand lift this object at all? A scripted power grasp (top-down or side), lifted into the success band.

Runs ``crossdex.grasps.scripted`` (IK waypoints for the arm, GRAB's first eigengrasp from open to closed through
the hand's trained retarget network) in the training env, one env per set-back, and lifts the palm so that a held
object's centre of mass would reach the success height. Writes ``docs/results/scripted_grasp-<object>-<date>.json``
(per hand and set-back: highest and final centre-of-mass height, success, the step an episode ended). A hand that
cannot lift the object this way may still learn another grasp; one that can shows the task is physically possible
with the scene's drives, friction and force limits. ``--action-noise S --copies N`` adds a PPO policy's exploration
noise to the script's actions, N envs per set-back: can a policy whose mean is this grasp see a success?

    crossdex grasp-check --object 025_mug --hands shadow,allegro,svh,ability
    crossdex grasp-check --object 025_mug --set-backs 0.04,0.06 --copies 4 --action-noise 0.8
    crossdex grasp-check --object 006_mustard_bottle --approach side --set-backs 0.03 --lift-extra 0.12
    crossdex grasp-check --object 031_spoon --hand-pose pinch --set-backs 0.0,0.02 --grasp-height 0.005
"""

from __future__ import annotations

import argparse
from pathlib import Path

from crossdex.cli.common import UsageError, from_args, step_list
from crossdex.cli.grasps import add_grasp_args, grasp_args
from crossdex.grasps.check import GraspCheckSettings, grasp_check


def add_arguments(p: argparse.ArgumentParser) -> None:
    add_grasp_args(p, copies=1)
    p.add_argument("--hold-steps", type=int, default=200,
                   help="control steps of the lift phase: the arm rises over the first half, then holds")
    p.add_argument("--action-noise", type=float, default=0.0,
                   help="std of Gaussian noise added to every normalised action (a PPO policy's exploration)")
    p.add_argument("--noise-on", choices=("all", "arm", "hand"), default="all",
                   help="which actions get the noise: all, the 6 arm targets, or the hand's")
    p.add_argument("--seed", type=int, default=0, help="of the action noise")
    p.add_argument("--lift-extra", type=float, default=0.0,
                   help="lift the palm this much higher (m), for a grasp in which the object slides down")
    p.add_argument("--grasp-height", type=float, default=None,
                   help="top: the palm's (power) or the pinch point's (pinch) height over the centre of mass when "
                        "the hand closes (m; default 0.05 / 0.0)")
    p.add_argument("--contacts-at", type=step_list, default=(),
                   help="control steps after which to record what holds the object (contacts, forces, drive use), "
                        "comma-separated, e.g. 479,560")
    p.add_argument("--results-dir", type=Path, default=None, help="default docs/results")


def run(args: argparse.Namespace) -> dict:
    hands, scene_overrides, scene = grasp_args(args)
    if args.action_noise < 0:
        raise UsageError(f"--action-noise {args.action_noise} must be >= 0")
    return grasp_check(from_args(GraspCheckSettings, args, hands=hands, scene=scene, scene_overrides=scene_overrides))
