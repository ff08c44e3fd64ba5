"""Evaluate a checkpoint on any hands, unseen ones included (``make eval CKPT=... [HANDS=...] [OBJ=...]``).

The checkpoint's env settings (objects, action space, observation flags) are read from the checkpoint itself;
``--object`` overrides the object(s). Teachers (``model_<iter>.pt``) write a ``teacher_eval`` JSON with the success
rate per hand; students (``student_<iter>.pt``, from ``make distill``) a ``student_eval`` JSON per hand and object.
``--from-start-states`` starts every episode from a captured grasp instead
(``crossdex start-states``; a diagnostic: can the policy lift what it already holds?) and writes a
``grasp_start_eval`` JSON, kept out of tables. ``--success-rule forced_lift`` scores with the official code's test
instead of 30 lifted steps in a row (``make tables`` has a main table for each rule).
``--start official`` starts every episode from the official code's start distribution (cfg/starts.yaml) instead of
the checkpoint's own. ``--env KEY=VALUE`` changes the checkpoint's env settings for this evaluation (e.g.
``arm_rest_pose=[0,0,0.8,0,0,0]`` or ``friction_range=[0.5,1.5]``: how robust is the policy?); such results name the
changes (``config.eval_env_overrides``) and are kept out of the tables too.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from crossdex.cli.common import (add_episodes_argument, add_overrides, default_device, from_args, positive_int,
                                 usage_errors)
from crossdex.envs.config import OWN_START, SUCCESS_RULES, start_settings
from crossdex.envs.start_states import start_stages_option
from crossdex.errors import CrossDexError
from crossdex.rl.env_settings import env_overrides_option
from crossdex.rl.checkpoint_eval import EvalSettings, evaluate_checkpoint


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--ckpt", type=Path, required=True)
    p.add_argument("--hands", default="all", help="'all', 'train', 'test' or a comma-separated list")
    p.add_argument("--object", default=None, help="object (teacher) or objects, 'ycb5' or 'all' (student)")
    p.add_argument("--envs-per-hand", type=positive_int, default=128)
    add_episodes_argument(p, "--episodes")
    p.add_argument("--device", default=default_device())
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--allow-standin-retarget", action="store_true")
    p.add_argument("--from-start-states", action="store_true",
                   help="every episode starts from a captured grasp of its object (a diagnostic)")
    p.add_argument("--start-stages", default=None,
                   help="with --from-start-states: the captured stages to start from (comma-separated; "
                        "reach, approach, pregrasp, grasp; default pregrasp,grasp)")
    p.add_argument("--success-rule", choices=SUCCESS_RULES, default="consecutive",
                   help="consecutive: 30 lifted steps in a row (the paper's text, the default); forced_lift: from "
                        "the first lifted step the targets are frozen for 30 steps and the hand must still be near "
                        "the object (the official code's test); cumulative: 30 lifted steps in all")
    p.add_argument("--start", default=OWN_START,
                   help="episode start distribution: 'own' (the checkpoint's) or a name of cfg/starts.yaml "
                        "('official': the official code's zero pose with 0.2 x joint range noise on arm and hand)")
    add_overrides(p, "--env", "cfg/env.yaml settings that replace the checkpoint's for this evaluation, e.g. "
                              "arm_rest_pose=[0,0,0.8,0,0,0] (results kept out of the tables)")
    p.add_argument("--results-dir", type=Path, default=None)


def run(args: argparse.Namespace) -> dict:
    with usage_errors(ValueError, CrossDexError):
        stages = start_stages_option(args.start_stages, args.from_start_states)
        start_settings(args.start)
        env_overrides = env_overrides_option(args.env, "--hands, --object, --envs-per-hand, --seed, "
                                                       "--from-start-states or --start-stages")
    return evaluate_checkpoint(from_args(EvalSettings, args, start_stages=stages, env_overrides=env_overrides))
