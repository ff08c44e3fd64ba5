"""Distil per-object teachers into one vision-based student (``make distill [OBJS=...] [ENVS=...] [ITERS=...]``).

One batch holds every object x every training hand (per-world object variants); the student sees the ``student``
observation (object point cloud, no object pose), each env's teacher the ``policy`` one. At the end the student and
the teachers are evaluated per hand and object (training hands, then zero-shot on the unseen hands) and a
``student_eval`` JSON is written.

``--start-state-fraction`` starts a share of the training resets from each world's object's captured states (the
teachers' curriculum, ``tools/capture_start_states.py``), and ``--eval-from-start-states`` scores student and
teachers from captured grasps instead of the rest pose (a diagnostic; a ``grasp_start_eval`` JSON, kept out of
tables).
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import torch

from crossdex.config import positive_int
from crossdex.envs import GraspEnv
from crossdex.errors import ConfigError, CrossDexError, run_command
from crossdex.hands import resolve_hands
from crossdex.objects.catalog import resolve_scene_objects
from crossdex.paths import output_dir
from crossdex.results import write_result
from crossdex.rl.checkpoint import load_checkpoint, newest_checkpoint
from crossdex.rl.dagger import DaggerTrainer, load_dagger_cfg
from crossdex.rl.evaluate import (add_episodes_argument, add_eval_rules_argument, check_evaluated, evaluate_by_object,
                                  evaluation_episodes, parse_eval_rules)
from crossdex.rl.runner import add_stop_at_argument, training_seconds
from crossdex.rl.experts import SHARED_ENV_KEYS, ExpertSet, find_experts
from crossdex.rl.env_settings import env_from_settings, inherited_overrides, saved_env_settings, settings_difference
from crossdex.rl.start_state_args import (add_start_state_args, parse_start_state_args,
                                          result_name, start_state_config, start_state_settings)
from crossdex.rl.train_teacher import evaluation_hands


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--objects", default="ycb5", help="'all', 'ycb5', a comma-separated list of YCB names (or 'box')")
    p.add_argument("--hands", default="train", help="training hands")
    p.add_argument("--envs", type=int, default=8192)
    p.add_argument("--iters", type=positive_int, default=1000, help="total DAgger iterations (including resumed ones)")
    p.add_argument("--device", default="cuda:0" if torch.cuda.is_available() else "cpu")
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
    args = p.parse_args(argv)
    parse_start_state_args(p, args)
    try:
        args.eval_rules = parse_eval_rules(args.eval_rules)
    except ConfigError as exc:
        p.error(str(exc))
    return args


def _env_settings(checkpoints: dict[str, Path]) -> tuple[dict, dict]:
    """The env and scene settings the teachers were trained with (action space, observation flags, physics,
    reward); they must all agree, since the student learns in one env."""
    first: tuple[str, tuple[dict, dict]] | None = None
    for obj, path in checkpoints.items():
        saved = (load_checkpoint(path, mmap=True).get("infos") or {}).get("env") or {}  # reads the infos only
        mine = saved_env_settings(saved)
        if first is None:
            first = (obj, mine)
            continue
        diff = settings_difference(first[1], mine)
        if diff is not None:
            key, theirs, ours = diff
            raise ConfigError(f"teacher of {obj} ({path}) was trained with {key} = {ours!r}, the teacher "
                              f"of {first[0]} with {theirs!r}: distil teachers trained in the same env")
    return first[1] if first else ({}, {})


def make_env(args: argparse.Namespace, hands: list[str], objects: list[str], num_envs: int,
             settings: tuple[dict, dict], success_steps: int = 60, evaluation: bool = False) -> GraspEnv:
    """The training env (``--start-state-fraction`` of its resets from captured states) or, with ``evaluation``,
    an evaluation env (from captured states only with ``--eval-from-start-states``)."""
    return env_from_settings(settings, num_envs=num_envs, hands=hands, objects=objects, device=args.device,
                             seed=args.seed, student_obs=True, success_steps=success_steps,
                             allow_standin_retarget=args.allow_standin_retarget,
                             **start_state_settings(args, evaluation))


def evaluate_student(args: argparse.Namespace, trainer: DaggerTrainer, hands: list[str], objects: list[str],
                     settings: tuple[dict, dict], envs_per_hand: int, train_hands: tuple[str, ...] = ()
                     ) -> tuple[dict[str, dict[str, dict[str, dict[str, float]]]], dict[str, str]]:
    """Per success rule (``args.eval_rules``), ``{"student": {object: {hand: rate}}, "teachers": ...}``: the
    student and (optionally) its teachers (``trainer.experts``, which label by object index and so serve any env
    over the same objects); and the hands that cannot be built (a ``train_hands`` one among them is an error)."""
    by_rule = {rule: {"student": {o: {} for o in objects}, "teachers": {o: {} for o in objects}}
               for rule in args.eval_rules}
    skipped = {}
    for hand in hands:
        try:
            env = make_env(args, [hand], objects, envs_per_hand, settings, success_steps=30, evaluation=True)
        except CrossDexError as exc:
            skipped[hand] = str(exc)
            print(f"evaluation of {hand} skipped: {exc}")
            continue
        policies = [("student", trainer.policy())]
        if args.teacher_eval:
            policies.append(("teachers", lambda obs, env=env: trainer.experts.actions(obs, env.object_index)))
        for rule, tables in by_rule.items():
            for who, policy in policies:
                rates = evaluate_by_object(env, policy, args.eval_episodes, 30,
                                           rest_pose=not args.eval_from_start_states, success_rule=rule)
                for obj, rate in rates[hand].items():
                    tables[who][obj][hand] = rate
        env.close()
    check_evaluated(hands, skipped, required=train_hands)
    if not args.teacher_eval:
        for tables in by_rule.values():
            tables["teachers"] = {}
    return by_rule, skipped


def rule_metrics(tables: dict[str, dict[str, dict[str, float]]]) -> dict[str, dict]:
    """One rule's student and teacher rates: means over the objects per hand, and per object."""
    student, teachers = tables["student"], tables["teachers"]
    return {"success": _mean_over_objects(student), "success_per_object": student,
            "teacher_success": _mean_over_objects(teachers) if teachers else {},
            "teacher_success_per_object": teachers}


def _mean_over_objects(table: dict[str, dict[str, float]]) -> dict[str, float]:
    hands = sorted({h for rates in table.values() for h in rates})
    return {h: sum(t[h] for t in table.values() if h in t) / sum(h in t for t in table.values()) for h in hands}


def main(argv: list[str] | None = None) -> dict:
    args = parse_args(argv)
    t0 = time.time()
    hands = resolve_hands(args.hands)
    objects = resolve_scene_objects(args.objects)
    tag = args.objects if args.objects in ("all", "ycb5") else f"{len(objects)}obj"
    run_dir = args.run_dir or output_dir("student", tag)
    run_dir.mkdir(parents=True, exist_ok=True)
    checkpoints = find_experts(objects, args.experts, args.teacher_runs)
    settings = _env_settings(checkpoints)
    recipe = inherited_overrides(load_checkpoint(next(iter(checkpoints.values())), mmap=True),
                                 start_state_fraction=args.start_state_fraction, start_stages=args.start_stages)
    torch.manual_seed(args.seed)
    env = make_env(args, hands, objects, args.envs, settings)
    experts = ExpertSet(checkpoints, objects, env.get_observations(), env.num_actions, args.device,
                        {k: getattr(env.cfg, k) for k in SHARED_ENV_KEYS})
    overrides = {} if args.save_interval is None else {"save_interval": args.save_interval}
    cfg = load_dagger_cfg(**overrides)
    trainer = DaggerTrainer(env, experts, cfg, run_dir, args.device)
    if args.resume:
        ckpt = newest_checkpoint(run_dir, "student")
        if ckpt is None:
            raise CrossDexError(f"--resume: no student_<iter>.pt checkpoint in {run_dir}")
        trainer.load(ckpt)
        print(f"resumed from {ckpt} at iteration {trainer.iteration}")
    t_train = time.time()
    trainer.learn(args.iters, training_seconds(args.time_limit, args.stop_at, t_train), run_dir)
    train_wall = time.time() - t_train
    samples = trainer.iteration * args.envs * cfg.num_steps_per_env

    eval_hands = evaluation_hands(args, hands)
    envs_per_hand = args.eval_envs or min(512, max(len(objects), args.envs // len(hands)))
    args.eval_episodes = evaluation_episodes(args.eval_episodes, args.device, envs_per_hand)
    by_rule, skipped = evaluate_student(args, trainer, eval_hands, objects, settings, envs_per_hand,
                                        train_hands=tuple(hands))
    scored = {rule: rule_metrics(tables) for rule, tables in by_rule.items()}
    metrics = {"objects": objects, "iterations": trainer.iteration, "samples": samples,
               "train_wall_s": round(train_wall, 2), "episodes_per_hand": args.eval_episodes,
               **scored[args.eval_rules[0]], "success_rule": args.eval_rules[0], "by_success_rule": scored,
               "criterion_steps": 30, "train_hands": hands,
               "not_evaluated": skipped, "checkpoint": str(newest_checkpoint(run_dir, "student")),
               "run_id": trainer.run_id}
    config = {"objects": objects, "hands": hands, "envs": args.envs, "iters": args.iters, "seed": args.seed,
              "device": args.device, "experts": {o: str(p) for o, p in checkpoints.items()}, **settings[0],
              "scene": settings[1],
              "dagger": {k: v for k, v in cfg.__dict__.items() if k != "student"}, "student": cfg.student.to_dict(),
              "resumed": args.resume, **start_state_config(args), **recipe}
    kind, what = result_name(args, "student_eval", tag, "student")
    path = write_result(kind, what, metrics, config, device=args.device, wall_s=time.time() - t0,
                        out_dir=args.results_dir)
    print(f"student success ({args.eval_rules[0]}): {metrics['success']}\n"
          f"teacher success ({args.eval_rules[0]}): {metrics['teacher_success']}\nresult: {path}")
    return {"result_path": path, "metrics": metrics, "run_dir": run_dir}


if __name__ == "__main__":
    run_command(main)
