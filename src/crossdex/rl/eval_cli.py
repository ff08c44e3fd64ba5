"""Evaluate a checkpoint on any hands, unseen ones included (``make eval CKPT=... [HANDS=...] [OBJ=...]``).

The checkpoint's env settings (objects, action space, observation flags) are read from the checkpoint itself;
``--object`` overrides the object(s). Teachers (``model_<iter>.pt``) write a ``teacher_eval`` JSON with the success
rate per hand; students (``student_<iter>.pt``, from ``make distill``) a ``student_eval`` JSON per hand and object.
``--from-start-states`` starts every episode from a captured grasp instead
(``tools/capture_start_states.py``; a diagnostic: can the policy lift what it already holds?) and writes a
``grasp_start_eval`` JSON, kept out of tables. ``--success-rule forced_lift`` scores with the official code's test
instead of 30 lifted steps in a row (``make tables`` has a main table for each rule).
``--start official`` starts every episode from the official code's start distribution (cfg/starts.yaml) instead of
the checkpoint's own. ``--env KEY=VALUE`` changes the checkpoint's env settings for this evaluation (e.g.
``arm_rest_pose=[0,0,0.8,0,0,0]`` or ``friction_range=[0.5,1.5]``: how robust is the policy?); such results name the
changes (``config.eval_env_overrides``) and are kept out of the tables too.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import torch

from crossdex.config import positive_int
from crossdex.envs import GraspEnv
from crossdex.envs.config import OWN_START, SUCCESS_RULES, start_settings
from crossdex.envs.start_states import bank_summary, start_stages_option
from crossdex.errors import CrossDexError, run_command
from crossdex.hands import resolve_hands
from crossdex.objects.catalog import resolve_scene_objects
from crossdex.results import write_result
from crossdex.rl.checkpoint import checkpoint_run_id, load_checkpoint
from crossdex.rl.config import load_train_cfg
from crossdex.rl.dagger import student_policy_from_checkpoint
from crossdex.rl.evaluate import add_episodes_argument, check_evaluated, evaluate_by_object, evaluation_episodes
from crossdex.rl.env_settings import (checkpoint_env, env_from_settings, env_overrides_option, saved_env_settings,
                                      with_env_overrides)
from crossdex.rl.runner import CrossDexRunner


def policy_from_checkpoint(ckpt: dict, env: GraspEnv, device: str):
    """The deterministic actor of ``ckpt`` for ``env`` (observation and action sizes must match)."""
    runner = CrossDexRunner(env, load_train_cfg(env.num_envs), log_dir=None, device=device)
    runner.alg.load(ckpt, {"actor": True}, strict=True)
    return runner.get_inference_policy(device=device)


def main(argv: list[str] | None = None) -> dict:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--ckpt", type=Path, required=True)
    p.add_argument("--hands", default="all", help="'all', 'train', 'test' or a comma-separated list")
    p.add_argument("--object", default=None, help="object (teacher) or objects, 'ycb5' or 'all' (student)")
    p.add_argument("--envs-per-hand", type=positive_int, default=128)
    add_episodes_argument(p, "--episodes")
    p.add_argument("--device", default="cuda:0" if torch.cuda.is_available() else "cpu")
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
    p.add_argument("--env", nargs="*", action="extend", default=[], metavar="KEY=VALUE",
                   help="cfg/env.yaml settings that replace the checkpoint's for this evaluation, e.g. "
                        "arm_rest_pose=[0,0,0.8,0,0,0] (results kept out of the tables)")
    p.add_argument("--results-dir", type=Path, default=None)
    args = p.parse_args(argv)
    try:
        stages = start_stages_option(args.start_stages, args.from_start_states)
        start = start_settings(args.start)
        env_overrides = env_overrides_option(args.env, "--hands, --object, --envs-per-hand, --seed, "
                                                       "--from-start-states or --start-stages")
    except (ValueError, CrossDexError) as exc:
        p.error(str(exc))
    t0 = time.time()
    ckpt = load_checkpoint(args.ckpt, map_location=args.device)
    saved = checkpoint_env(ckpt, args.ckpt)
    is_student = "student_state_dict" in ckpt
    if args.object:
        objects = resolve_scene_objects(args.object)
    else:
        objects = list(saved["objects"])
    if not is_student:
        objects = objects[:1]  # a teacher is scored on one object
    env_keys, scene_keys = saved_env_settings(saved)  # the physics and reward it was trained in
    env_keys = with_env_overrides(env_keys, env_overrides)  # a bad one ends the run here, not as a skipped hand
    settings = env_keys, scene_keys
    per_object, skipped, banks = {o: {} for o in objects}, {}, {}
    args.episodes = evaluation_episodes(args.episodes, args.device, max(args.envs_per_hand, len(objects)))
    hands = resolve_hands(args.hands)
    for hand in hands:
        try:
            env = env_from_settings(settings, num_envs=max(args.envs_per_hand, len(objects)), hands=[hand],
                                    objects=objects, device=args.device, seed=args.seed, success_steps=30,
                                    student_obs=is_student, allow_standin_retarget=args.allow_standin_retarget,
                                    start_state_fraction=1.0 if args.from_start_states else 0.0,
                                    start_state_stages=stages)
        except CrossDexError as exc:
            skipped[hand] = str(exc)
            print(f"{hand}: skipped ({exc})")
            continue
        if args.from_start_states:
            banks[hand] = {o: bank_summary(o, hand) for o in objects}
        policy = (student_policy_from_checkpoint(ckpt, args.device) if is_student
                  else policy_from_checkpoint(ckpt, env, args.device))
        with env.start_distribution(start):
            rates = evaluate_by_object(env, policy, args.episodes, 30, rest_pose=not args.from_start_states,
                                       success_rule=args.success_rule)
        for obj, rate in rates[hand].items():
            per_object[obj][hand] = rate
        print(f"{hand}: success {[round(per_object[o][hand], 3) for o in objects]} on {objects}")
        env.close()
    check_evaluated(hands, skipped)
    success = {h: sum(per_object[o][h] for o in objects) / len(objects)
               for h in hands if h not in skipped}
    common = {"iterations": int(ckpt["iter"]) + 1, "episodes_per_hand": args.episodes, "success": success,
              "criterion_steps": 30, "success_rule": args.success_rule, "start": args.start,
              "train_hands": saved["hands"],
              "not_evaluated": skipped, "checkpoint": str(args.ckpt), "run_id": checkpoint_run_id(ckpt)}
    config = {"ckpt": str(args.ckpt), "hands": args.hands, "envs_per_hand": args.envs_per_hand, "seed": args.seed,
              "from_start_states": args.from_start_states, **env_keys, "scene": scene_keys,
              **(ckpt.get("infos") or {}).get("overrides", {})}  # the training recipe, where the checkpoint has it
    if env_overrides:
        config["eval_env_overrides"] = env_overrides
    if banks:
        config["start_state_banks"], config["start_state_stages"] = banks, list(stages)
    if is_student:
        one = objects[0] if len(objects) == 1 else f"{len(objects)}obj"
        what = f"student-{one}-eval" if args.from_start_states else f"{len(objects)}obj-eval"
        metrics = {"objects": objects, "success_per_object": per_object, **common}
    else:
        what = f"{objects[0]}-eval"
        metrics = {"object": objects[0], **common}
    kind = "grasp_start_eval" if args.from_start_states else ("student_eval" if is_student else "teacher_eval")
    path = write_result(kind, what, metrics, config, device=args.device, wall_s=time.time() - t0,
                        out_dir=args.results_dir)
    print(f"result: {path}")
    return {"result_path": path, "metrics": metrics}


if __name__ == "__main__":
    run_command(main)
