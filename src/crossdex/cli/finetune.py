"""Finetune a pretrained policy on one (unseen) hand: PPO + beta * KL(pi || pi0) (``make finetune HAND=leap``).

    crossdex finetune --hand leap --from runs/teacher/025_mug/model_999.pt [--object 025_mug]
        [--method crossdex|mt_raw_a|...|no_pretrain] [--kl-coef 0.1] [--iters 500] [--envs 8192] [--resume]

The env (action space, observation flags, k, retarget objective) is the one the checkpoint was trained with; the
hand is ``--hand``. ``--method`` names the pretraining method and is checked against the checkpoint (default:
inferred from it); ``no_pretrain`` trains the same env from a random initialisation with beta = 0 (``--from``
then only supplies the env settings, and may be left out for CrossDex's). pi0 is a frozen copy of the pretrained
actor (:mod:`crossdex.rl.kl_ppo`); checkpoints (atomic, ``model_<iter>.pt``) keep it, so ``--resume`` continues
with the same anchor. A missing retarget network of the hand is trained first (``crossdex retarget``) unless
``--allow-standin-retarget``. Ends with a deterministic 30-step-criterion evaluation and a ``finetune_eval`` JSON.

``--env KEY=VALUE`` replaces settings of the pretrained env for training and evaluation (e.g. a bent-elbow
``arm_rest_pose``); the result records them (``config.finetune_env_overrides``) and the checkpoints keep them. The
run's recipe (``config.env_overrides``, the tables' recipe column) is the pretrained run's with these on top.

``--start-state-fraction`` starts a share of the training resets from the hand's captured states
and ``--eval-from-start-states`` evaluates from captured grasps (a ``grasp_start_eval`` JSON, kept out of tables):
:mod:`crossdex.rl.start_state_options`.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from crossdex.cli.common import (add_episodes_argument, add_eval_rules_argument, add_overrides, add_start_state_args,
                                 add_stop_at_argument, default_device, from_args, positive_int,
                                 start_state_options, usage_errors)
from crossdex.rl.baselines import method_names
from crossdex.rl.env_settings import env_overrides_option
from crossdex.rl.evaluate import parse_eval_rules
from crossdex.rl.finetune import NO_PRETRAIN, FinetuneSettings, finetune, load_finetune_cfg


def add_arguments(p: argparse.ArgumentParser) -> None:
    cfg = load_finetune_cfg()
    p.add_argument("--hand", required=True, help="the hand to finetune on (e.g. leap, inspire)")
    p.add_argument("--from", dest="from_ckpt", type=Path, default=None, help="pretrained checkpoint (model_<iter>.pt)")
    p.add_argument("--object", default=None, help="object(s): a name, 'box', a set (ycb5) or a comma list "
                                                  "(default: the checkpoint's)")
    p.add_argument("--method", default=None, choices=[*method_names(), NO_PRETRAIN],
                   help="pretraining method, checked against the checkpoint (default: inferred from it)")
    p.add_argument("--kl-coef", type=float, default=None, help=f"beta (default cfg/finetune.yaml: {cfg.kl_coef})")
    p.add_argument("--iters", type=positive_int, default=cfg.iterations,
                   help="total PPO iterations (including resumed ones)")
    p.add_argument("--envs", type=int, default=8192)
    p.add_argument("--device", default=default_device())
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--run-dir", type=Path, default=None, help="default: runs/finetune/<hand>-<method>-<object>")
    p.add_argument("--resume", action="store_true", help="continue from the newest checkpoint in --run-dir")
    p.add_argument("--time-limit", type=float, default=None, help="minutes of training at most")
    add_stop_at_argument(p)
    p.add_argument("--save-interval", type=positive_int, default=None)
    add_episodes_argument(p, what="episodes in the final evaluation")
    add_eval_rules_argument(p)
    p.add_argument("--eval-envs", type=positive_int, default=None,
                   help="envs for evaluation (default: the training env)")
    p.add_argument("--allow-standin-retarget", action="store_true", help="tests only: no trained retarget nets")
    add_overrides(p, "--env", "cfg/env.yaml settings that replace the pretrained policy's, e.g. "
                              "arm_rest_pose=[0,0,0.8,0,0,0]")
    add_start_state_args(p)
    p.add_argument("--results-dir", type=Path, default=None)


def settings(args: argparse.Namespace) -> FinetuneSettings:
    start_states = start_state_options(args)
    with usage_errors():
        eval_rules = tuple(parse_eval_rules(args.eval_rules))
        env = env_overrides_option(args.env, "--hand, --object, --envs, --seed or --start-state-fraction")
    return from_args(FinetuneSettings, args, eval_rules=eval_rules, env=env, start_states=start_states)


def run(args: argparse.Namespace) -> dict:
    return finetune(settings(args))
