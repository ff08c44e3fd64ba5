"""Distil per-object teachers into one vision-based student (``make distill [OBJS=...] [ENVS=...] [ITERS=...]``).

One batch holds every object x every training hand (per-world object variants); the student sees the ``student``
observation (object point cloud, no object pose), each env's teacher the ``policy`` one. At the end the student and
the teachers are evaluated per hand and object (training hands, then zero-shot on the unseen hands) and a
``student_eval`` JSON is written.

``--start-state-fraction`` starts a share of the training resets from each world's object's captured states (the
teachers' curriculum, ``crossdex start-states``), and ``--eval-from-start-states`` scores student and
teachers from captured grasps instead of the rest pose (a diagnostic; a ``grasp_start_eval`` JSON, kept out of
tables).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from crossdex.cli.common import (add_episodes_argument, add_eval_rules_argument, add_start_state_args,
                                 add_stop_at_argument, default_device, from_args, positive_int,
                                 start_state_options, usage_errors)
from crossdex.errors import ConfigError
from crossdex.rl.evaluate import parse_eval_rules
from crossdex.rl.train_student import StudentSettings, distill


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--objects", default="ycb5", help="'all', 'ycb5', a comma-separated list of YCB names (or 'box')")
    p.add_argument("--hands", default="train", help="training hands")
    p.add_argument("--envs", type=int, default=8192)
    p.add_argument("--iters", type=positive_int, default=1000, help="total DAgger iterations (including resumed ones)")
    p.add_argument("--device", default=default_device())
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--experts", type=Path, default=None, help="object -> checkpoint YAML (default cfg/experts.yaml)")
    p.add_argument("--teacher-runs", type=Path, default=None, help="folder of <object>/model_<iter>.pt teacher runs")
    p.add_argument("--run-dir", type=Path, default=None, help="default: runs/student/<objects>")
    p.add_argument("--resume", action="store_true")
    p.add_argument("--time-limit", type=float, default=None, help="minutes of training at most")
    add_stop_at_argument(p)
    p.add_argument("--save-interval", type=positive_int, default=None)
    add_episodes_argument(p, what="episodes per hand (split over the objects)")
    p.add_argument("--eval-envs", type=positive_int, default=None, help="envs per hand for evaluation (default <= 512)")
    p.add_argument("--eval-hands", default="train+test", help="'train+test', 'train', or a list")
    add_eval_rules_argument(p)
    p.add_argument("--no-teacher-eval", dest="teacher_eval", action="store_false",
                   help="skip scoring the teachers on the same protocol (the teacher -> student gap)")
    p.add_argument("--allow-standin-retarget", action="store_true", help="tests only: no trained retarget nets")
    add_start_state_args(p)
    p.add_argument("--results-dir", type=Path, default=None)


def settings(args: argparse.Namespace) -> StudentSettings:
    start_states = start_state_options(args)
    with usage_errors(ConfigError):
        eval_rules = tuple(parse_eval_rules(args.eval_rules))
    return from_args(StudentSettings, args, eval_rules=eval_rules, start_states=start_states)


def run(args: argparse.Namespace) -> dict:
    return distill(settings(args))
