"""Train a state-based PPO teacher for one object with several hands (``make teacher OBJ=...``).

Checkpoints (``model_<iter>.pt``, atomic) and tensorboard logs go to ``--run-dir``; ``--resume`` continues from
the newest checkpoint there (iteration counter and optimizer state restored). At the end the policy is
evaluated deterministically with the 30-step success criterion on the training hands and, zero-shot, on the
unseen hands, and a ``teacher_eval`` result JSON is written.

Several GPUs: ``python -m torch.distributed.run --nproc_per_node=N -m crossdex.cli teacher ...`` runs one
process per GPU with ``--envs`` envs each (seed + rank); gradients are averaged by rsl-rl, and rank 0 alone logs,
checkpoints, evaluates and writes the result (docs/multi-gpu.md).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from crossdex.cli.common import (UsageError, ablations, add_episodes_argument, add_eval_rules_argument,
                                 add_method_args, add_overrides, add_stop_at_argument, default_device, from_args,
                                 positive_int, usage_errors)
from crossdex.config import parse_overrides
from crossdex.envs.config import OWN_START
from crossdex.errors import ConfigError
from crossdex.rl import distributed
from crossdex.rl.evaluate import parse_eval_rules, parse_eval_starts
from crossdex.rl.train_teacher import TeacherSettings, check_names, run_overrides, train


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--object", required=True, help="YCB object name (or 'box')")
    p.add_argument("--hands", default="train",
                   help="training hands: 'train' (the registry's), 'test', 'all' or comma-separated names")
    p.add_argument("--envs", type=int, default=8192)
    p.add_argument("--iters", type=positive_int, default=1000, help="total PPO iterations (including resumed ones)")
    p.add_argument("--device", default=default_device())
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--run-dir", type=Path, default=None, help="default: runs/teacher/<object>")
    p.add_argument("--resume", action="store_true")
    p.add_argument("--init-from", type=Path, default=None, metavar="CKPT",
                   help="continue the run of CKPT (e.g. a slim checkpoint, crossdex.rl.checkpoint.slim_checkpoint) "
                        "in --run-dir: its weights, iteration count and run id, with a fresh optimizer (Adam's "
                        "moments and the adaptive learning rate start again); the env settings must match")
    p.add_argument("--time-limit", type=float, default=None,
                   help="minutes of training at most (checked between checkpoint chunks); evaluation comes after")
    add_stop_at_argument(p)
    p.add_argument("--save-interval", type=positive_int, default=None)
    p.add_argument("--resume-with-new-settings", action="store_true",
                   help="resume although --env/--scene settings differ from the checkpoint's (e.g. a reward change)")
    add_episodes_argument(p, what="episodes per hand in the final evaluation")
    p.add_argument("--eval-envs", type=positive_int, default=None,
                   help="envs per hand for evaluation (default: <= 512)")
    p.add_argument("--eval-hands", default="train+test", help="'train+test', 'train', or a list")
    add_eval_rules_argument(p, "consecutive,forced_lift")
    p.add_argument("--eval-starts", default=f"{OWN_START},official",
                   help="start distributions of the final evaluation, comma-separated: 'own' (the run's) and the "
                        "names of cfg/starts.yaml ('official': the official code's); the first is the headline")
    p.add_argument("--allow-standin-retarget", action="store_true", help="tests only: no trained retarget nets")
    p.add_argument("--action-mode", default="eigengrasp", choices=["eigengrasp", "raw"],
                   help="raw: hand joint targets padded to the largest hand (the MT-Raw-A baseline)")
    p.add_argument("--recipe", default=None,
                   help="a training recipe of cfg/recipes/ (its env, scene and ppo overrides; the command line's win)")
    p.add_argument("--start", default=OWN_START,
                   help="the training episodes' start distribution: 'own' (cfg/env.yaml and the recipe) or a name "
                        "of cfg/starts.yaml ('official': the official code's), over the recipe's, under --env")
    add_overrides(p, "--env", "cfg/env.yaml overrides, e.g. action_moving_average=0.2 mass_range=[0.5,1.5]")
    add_overrides(p, "--scene", "cfg/scene.yaml overrides, e.g. substeps=2 contact_solref=[0.02,1.0]")
    add_overrides(p, "--ppo", "cfg/ppo.yaml overrides with dotted keys, e.g. actor.distribution_cfg.init_std=0.3")
    add_method_args(p)  # --method (crossdex, mt_raw_oa, mt_raw_a, mt_raw_o) and the ablation knobs
    p.add_argument("--results-dir", type=Path, default=None)
    p.add_argument("--no-record", dest="record", action="store_false", help="skip ONNX, MCAP and image strip")
    p.add_argument("--record-steps", type=int, default=None, help="steps of the recorded rollout (default: an episode)")
    p.add_argument("--dist-backend", default=None, choices=distributed.BACKENDS,
                   help="torch.distributed backend under torchrun (default: nccl on CUDA, gloo on the CPU)")
    p.add_argument("--dump-rank-state", type=Path, default=None,
                   help="every rank writes its final weights and what it wrote to DIR/rank<r>.pt (sync checks)")


def settings(args: argparse.Namespace) -> TeacherSettings:
    """The checked :class:`TeacherSettings` of the options: bad rules, starts, recipes and override keys are usage
    errors; an unknown object or evaluation hand a :class:`CrossDexError`."""
    if args.resume and args.init_from is not None:
        raise UsageError("--resume and --init-from exclude each other: --resume continues the run folder's own "
                         "checkpoint")
    with usage_errors(ConfigError):
        eval_rules = parse_eval_rules(args.eval_rules)
        eval_starts = parse_eval_starts(args.eval_starts)
        env, scene, ppo = run_overrides(args.recipe, args.start, parse_overrides(args.env, "--env"),
                                        parse_overrides(args.scene, "--scene"), parse_overrides(args.ppo, "--ppo"))
    s = from_args(TeacherSettings, args, eval_rules=tuple(eval_rules), eval_starts=tuple(eval_starts), env=env,
                  scene=scene, ppo=ppo, ablations=ablations(args))
    check_names(s)
    return s


def run(args: argparse.Namespace) -> dict:
    return train(settings(args))
