"""Distil per-object teachers into one vision-based student (``crossdex distill``, ``make distill``).

One batch holds every object x every training hand (per-world object variants); the student sees the ``student``
observation (object point cloud, no object pose), each env's teacher the ``policy`` one. At the end the student and
the teachers are evaluated per hand and object (training hands, then zero-shot on the unseen hands) and a
``student_eval`` JSON is written. Start states (:class:`~crossdex.rl.start_state_options.StartStateOptions`) start
a share of the training resets from each world's object's captured states, or score from captured grasps.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace
from pathlib import Path

import torch

from crossdex.envs import GraspEnv
from crossdex.errors import ConfigError, CrossDexError
from crossdex.hands import resolve_hands
from crossdex.objects.catalog import resolve_scene_objects
from crossdex.paths import output_dir
from crossdex.results import write_result
from crossdex.rl.checkpoint import load_checkpoint, newest_checkpoint
from crossdex.rl.dagger import DaggerTrainer, load_dagger_cfg
from crossdex.rl.evaluate import check_evaluated, evaluate_by_object, evaluation_episodes
from crossdex.rl.run_settings import RunSettings
from crossdex.rl.runner import training_seconds
from crossdex.rl.experts import SHARED_ENV_KEYS, ExpertSet, find_experts
from crossdex.rl.env_settings import env_from_settings, inherited_overrides, saved_env_settings, settings_difference
from crossdex.rl.start_state_options import StartStateOptions
from crossdex.rl.train_teacher import evaluation_hands


@dataclass(frozen=True, kw_only=True)
class StudentSettings(RunSettings):
    """One distillation run (``crossdex distill``'s options): objects and hands, the teachers (an object ->
    checkpoint YAML, a folder of teacher runs), the evaluation (hands, rules, the teachers scored too) and start
    states."""

    objects: str = "ycb5"
    hands: str = "train"
    envs: int = 8192
    iters: int = 1000
    experts: Path | None = None
    teacher_runs: Path | None = None
    eval_hands: str = "train+test"
    eval_rules: tuple[str, ...] = ("consecutive",)
    teacher_eval: bool = True
    start_states: StartStateOptions = StartStateOptions()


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


def make_env(s: StudentSettings, hands: list[str], objects: list[str], num_envs: int,
             settings: tuple[dict, dict], success_steps: int = 60, evaluation: bool = False) -> GraspEnv:
    """The training env (``start_states.fraction`` of its resets from captured states) or, with ``evaluation``,
    an evaluation env (from captured states only with ``start_states.eval_from_start_states``)."""
    return env_from_settings(settings, num_envs=num_envs, hands=hands, objects=objects, device=s.device,
                             seed=s.seed, student_obs=True, success_steps=success_steps,
                             allow_standin_retarget=s.allow_standin_retarget,
                             **s.start_states.settings(evaluation))


def evaluate_student(s: StudentSettings, trainer: DaggerTrainer, hands: list[str], objects: list[str],
                     settings: tuple[dict, dict], envs_per_hand: int, train_hands: tuple[str, ...] = ()
                     ) -> tuple[dict[str, dict[str, dict[str, dict[str, float]]]], dict[str, str]]:
    """Per success rule (``s.eval_rules``), ``{"student": {object: {hand: rate}}, "teachers": ...}``: the
    student and (optionally) its teachers (``trainer.experts``, which label by object index and so serve any env
    over the same objects); and the hands that cannot be built (a ``train_hands`` one among them is an error)."""
    by_rule = {rule: {"student": {o: {} for o in objects}, "teachers": {o: {} for o in objects}}
               for rule in s.eval_rules}
    skipped = {}
    for hand in hands:
        try:
            env = make_env(s, [hand], objects, envs_per_hand, settings, success_steps=30, evaluation=True)
        except CrossDexError as exc:
            skipped[hand] = str(exc)
            print(f"evaluation of {hand} skipped: {exc}")
            continue
        policies = [("student", trainer.policy())]
        if s.teacher_eval:
            policies.append(("teachers", lambda obs, env=env: trainer.experts.actions(obs, env.object_index)))
        for rule, tables in by_rule.items():
            for who, policy in policies:
                rates = evaluate_by_object(env, policy, s.eval_episodes, 30,
                                           rest_pose=not s.start_states.eval_from_start_states, success_rule=rule)
                for obj, rate in rates[hand].items():
                    tables[who][obj][hand] = rate
        env.close()
    check_evaluated(hands, skipped, required=train_hands)
    if not s.teacher_eval:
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


def distill(s: StudentSettings) -> dict:
    """Train the student, evaluate it (and its teachers), write the result; returns its path, metrics, run folder."""
    t0 = time.time()
    hands = resolve_hands(s.hands)
    objects = resolve_scene_objects(s.objects)
    tag = s.objects if s.objects in ("all", "ycb5") else f"{len(objects)}obj"
    run_dir = s.run_dir or output_dir("student", tag)
    run_dir.mkdir(parents=True, exist_ok=True)
    checkpoints = find_experts(objects, s.experts, s.teacher_runs)
    settings = _env_settings(checkpoints)
    recipe = inherited_overrides(load_checkpoint(next(iter(checkpoints.values())), mmap=True),
                                 start_state_fraction=s.start_states.fraction,
                                 start_stages=s.start_states.stages)
    torch.manual_seed(s.seed)
    env = make_env(s, hands, objects, s.envs, settings)
    experts = ExpertSet(checkpoints, objects, env.get_observations(), env.num_actions, s.device,
                        {k: getattr(env.cfg, k) for k in SHARED_ENV_KEYS})
    overrides = {} if s.save_interval is None else {"save_interval": s.save_interval}
    cfg = load_dagger_cfg(**overrides)
    trainer = DaggerTrainer(env, experts, cfg, run_dir, s.device)
    if s.resume:
        ckpt = newest_checkpoint(run_dir, "student")
        if ckpt is None:
            raise CrossDexError(f"--resume: no student_<iter>.pt checkpoint in {run_dir}")
        trainer.load(ckpt)
        print(f"resumed from {ckpt} at iteration {trainer.iteration}")
    t_train = time.time()
    trainer.learn(s.iters, training_seconds(s.time_limit, s.stop_at, t_train), run_dir)
    train_wall = time.time() - t_train
    samples = trainer.iteration * s.envs * cfg.num_steps_per_env

    eval_hands = evaluation_hands(s.eval_hands, hands)
    envs_per_hand = s.eval_envs or min(512, max(len(objects), s.envs // len(hands)))
    s = replace(s, eval_episodes=evaluation_episodes(s.eval_episodes, s.device, envs_per_hand))
    by_rule, skipped = evaluate_student(s, trainer, eval_hands, objects, settings, envs_per_hand,
                                        train_hands=tuple(hands))
    scored = {rule: rule_metrics(tables) for rule, tables in by_rule.items()}
    metrics = {"objects": objects, "iterations": trainer.iteration, "samples": samples,
               "train_wall_s": round(train_wall, 2), "episodes_per_hand": s.eval_episodes,
               **scored[s.eval_rules[0]], "success_rule": s.eval_rules[0], "by_success_rule": scored,
               "criterion_steps": 30, "train_hands": hands,
               "not_evaluated": skipped, "checkpoint": str(newest_checkpoint(run_dir, "student")),
               "run_id": trainer.run_id}
    config = {"objects": objects, "hands": hands, "envs": s.envs, "iters": s.iters, "seed": s.seed,
              "device": s.device, "experts": {o: str(p) for o, p in checkpoints.items()}, **settings[0],
              "scene": settings[1],
              "dagger": {k: v for k, v in cfg.__dict__.items() if k != "student"}, "student": cfg.student.to_dict(),
              "resumed": s.resume, **s.start_states.config(), **recipe}
    kind, what = s.start_states.result_name("student_eval", tag, "student")
    path = write_result(kind, what, metrics, config, device=s.device, wall_s=time.time() - t0,
                        out_dir=s.results_dir)
    print(f"student success ({s.eval_rules[0]}): {metrics['success']}\n"
          f"teacher success ({s.eval_rules[0]}): {metrics['teacher_success']}\nresult: {path}")
    return {"result_path": path, "metrics": metrics, "run_dir": run_dir}

