"""Train a state-based PPO teacher for one object with several hands (``make teacher OBJ=...``).

Checkpoints (``model_<iter>.pt``, atomic) and tensorboard logs go to ``--run-dir``; ``--resume`` continues from
the newest checkpoint there (iteration counter and optimizer state restored). At the end the policy is
evaluated deterministically with the 30-step success criterion on the training hands and, zero-shot, on the
unseen hands, and a ``teacher_eval`` result JSON is written.

Several GPUs: ``python -m torch.distributed.run --nproc_per_node=N -m crossdex.rl.train_teacher ...`` runs one
process per GPU with ``--envs`` envs each (seed + rank); gradients are averaged by rsl-rl, and rank 0 alone logs,
checkpoints, evaluates and writes the result (docs/multi-gpu.md).
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

import torch

from crossdex.config import parse_overrides, positive_int
from crossdex.envs import GraspEnv, GraspEnvCfg, load_env_cfg
from crossdex.envs.config import OWN_START, start_settings, start_values
from crossdex.errors import ConfigError, CrossDexError, run_command
from crossdex.hands import resolve_hands, test_hand_names
from crossdex.objects.catalog import object_info
from crossdex.paths import output_dir
from crossdex.results import write_result
from crossdex.rl import distributed
from crossdex.rl.baselines import add_method_args, overrides_from_args, variant_keys
from crossdex.rl.checkpoint import load_checkpoint, newest_checkpoint
from crossdex.rl.config import load_recipe, load_train_cfg
from crossdex.rl.evaluate import (add_episodes_argument, add_eval_rules_argument, check_evaluated,
                                  evaluate_outcomes, evaluation_episodes, parse_eval_rules, parse_eval_starts)
from crossdex.rl.recording import image_strip, rollout, write_mcap
from crossdex.rl.env_settings import saved_env_settings, settings_difference, settings_infos
from crossdex.rl.runner import CrossDexRunner, add_stop_at_argument, training_seconds
from crossdex.scene.config import SceneCfg, load_scene_cfg


def latest_checkpoint(run_dir: Path) -> Path | None:
    """The newest teacher checkpoint ``model_<iter>.pt`` in ``run_dir`` (None if there is none)."""
    return newest_checkpoint(run_dir, "model")


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--object", required=True, help="YCB object name (or 'box')")
    p.add_argument("--hands", default="train",
                   help="training hands: 'train' (the registry's), 'test', 'all' or comma-separated names")
    p.add_argument("--envs", type=int, default=8192)
    p.add_argument("--iters", type=positive_int, default=1000, help="total PPO iterations (including resumed ones)")
    p.add_argument("--device", default="cuda:0" if torch.cuda.is_available() else "cpu")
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
    p.add_argument("--env", nargs="*", action="extend", default=[], metavar="KEY=VALUE",
                   help="cfg/env.yaml overrides, e.g. action_moving_average=0.2 mass_range=[0.5,1.5]")
    p.add_argument("--scene", nargs="*", action="extend", default=[], metavar="KEY=VALUE",
                   help="cfg/scene.yaml overrides, e.g. substeps=2 contact_solref=[0.02,1.0]")
    p.add_argument("--ppo", nargs="*", action="extend", default=[], metavar="KEY=VALUE",
                   help="cfg/ppo.yaml overrides with dotted keys, e.g. actor.distribution_cfg.init_std=0.3")
    add_method_args(p)  # --method (crossdex, mt_raw_oa, mt_raw_a, mt_raw_o) and the ablation knobs
    p.add_argument("--results-dir", type=Path, default=None)
    p.add_argument("--no-record", dest="record", action="store_false", help="skip ONNX, MCAP and image strip")
    p.add_argument("--record-steps", type=int, default=None, help="steps of the recorded rollout (default: an episode)")
    p.add_argument("--dist-backend", default=None, choices=distributed.BACKENDS,
                   help="torch.distributed backend under torchrun (default: nccl on CUDA, gloo on the CPU)")
    p.add_argument("--dump-rank-state", type=Path, default=None,
                   help="every rank writes its final weights and what it wrote to DIR/rank<r>.pt (sync checks)")
    args = p.parse_args(argv)
    if args.resume and args.init_from is not None:
        p.error("--resume and --init-from exclude each other: --resume continues the run folder's own checkpoint")
    try:
        args.eval_rules = parse_eval_rules(args.eval_rules)
        args.eval_starts = parse_eval_starts(args.eval_starts)
        args.env, args.scene = parse_overrides(args.env, "--env"), parse_overrides(args.scene, "--scene")
        args.ppo = parse_overrides(args.ppo, "--ppo")
        recipe = load_recipe(args.recipe) if args.recipe is not None else {"env": {}, "scene": {}, "ppo": {}}
        args.env = {**recipe["env"], **start_settings(args.start), **args.env}
        args.scene, args.ppo = {**recipe["scene"], **args.scene}, {**recipe["ppo"], **args.ppo}
        load_train_cfg(1, overrides=args.ppo)  # a bad key fails here, before any env is built
    except ConfigError as exc:
        p.error(str(exc))  # one usage line, exit status 2
    if args.object != "box":
        object_info(args.object)  # an unknown object or a missing mesh fails here, before any hand is loaded
    if args.eval_hands not in ("train", "train+test"):
        resolve_hands(args.eval_hands)  # so does an unknown evaluation hand, not after training
    return args


def env_cfgs(args: argparse.Namespace, hands: list[str], num_envs: int, success_steps: int = 60,
             seed: int | None = None, evaluation: bool = False) -> tuple[GraspEnvCfg, SceneCfg]:
    """The env and scene settings of :func:`make_env` (checked, nothing built)."""
    overrides = {**overrides_from_args(args)[1], **args.env}
    if evaluation:
        overrides["start_state_fraction"] = 0.0
    cfg = load_env_cfg(num_envs=num_envs, hands=hands, objects=[args.object], device=args.device,
                       seed=args.seed if seed is None else seed,
                       success_steps=success_steps, allow_standin_retarget=args.allow_standin_retarget, **overrides)
    return cfg, load_scene_cfg(**args.scene)


def make_env(args: argparse.Namespace, hands: list[str], num_envs: int, success_steps: int = 60,
             seed: int | None = None, evaluation: bool = False) -> GraspEnv:
    """The training env, or with ``evaluation`` one without start states (every episode from the rest pose)."""
    cfg, scene = env_cfgs(args, hands, num_envs, success_steps, seed, evaluation)
    return GraspEnv(cfg, scene=scene)


def evaluation_hands(args: argparse.Namespace, train_hands: list[str]) -> list[str]:
    if args.eval_hands == "train":
        return train_hands
    if args.eval_hands == "train+test":
        return train_hands + [h for h in test_hand_names() if h not in train_hands]
    return resolve_hands(args.eval_hands)


def evaluate_hands(args: argparse.Namespace, policy, hands: list[str], envs_per_hand: int, train_hands: list[str]
                   ) -> tuple[dict[str, dict[str, dict[str, dict[str, float]]]], dict[str, str]]:
    """Success and fall rate per start distribution (``args.eval_starts``), success rule (``args.eval_rules``) and
    hand, 30-step criterion: ``{start: {rule: {"success": {hand: rate}, "fall": {hand: rate}}}}``; a test hand whose
    env cannot be built (no retarget net) is reported instead, a training hand that cannot be is an error."""
    by_start = {start: {rule: {"success": {}, "fall": {}} for rule in args.eval_rules} for start in args.eval_starts}
    skipped = {}
    for hand in hands:  # one env per hand keeps a missing retarget net from blocking the others
        try:
            eval_env = make_env(args, [hand], envs_per_hand, success_steps=30, evaluation=True)
        except CrossDexError as exc:
            skipped[hand] = str(exc)
            print(f"evaluation of {hand} skipped: {exc}")
            continue
        scored = {}  # (start values, rule) -> outcome: a start that draws as one already scored is not run again
        for start, by_rule in by_start.items():
            settings = start_settings(start)
            values = start_values(eval_env.cfg, settings)
            with eval_env.start_distribution(settings):
                for rule, rates in by_rule.items():
                    if (values, rule) not in scored:
                        scored[values, rule] = evaluate_outcomes(eval_env, policy, args.eval_episodes,
                                                                 criterion_steps=30, success_rule=rule)
                    for key, per_hand in rates.items():
                        per_hand[hand] = scored[values, rule][hand][key]
        eval_env.close()
    check_evaluated(hands, skipped, required=tuple(train_hands))
    return by_start, skipped


def export_artifacts(args: argparse.Namespace, runner: CrossDexRunner, env: GraspEnv, run_dir: Path) -> dict[str, str]:
    """ONNX actor, an MCAP rollout of one episode per hand and an image strip, next to the checkpoints."""
    out = {}
    runner.export_policy_to_onnx(str(run_dir), "policy.onnx")
    out["onnx"] = str(run_dir / "policy.onnx")
    policy = runner.get_inference_policy(device=args.device)
    frames = rollout(env, policy, args.record_steps or env.max_episode_length)
    out["mcap"] = str(write_mcap(frames, run_dir / "rollout.mcap", env.scene.control_dt))
    strip = image_strip(env, frames, run_dir / "rollout.png")
    if strip is not None:
        out["image_strip"] = str(strip)
    return out


def resume_checkpoint(run_dir: Path) -> Path:
    """Rank 0's newest checkpoint, the same path on every rank."""
    ckpt = distributed.broadcast_object(latest_checkpoint(run_dir) if distributed.is_main_process() else None)
    if ckpt is None:
        raise CrossDexError(f"--resume: no model_<iter>.pt checkpoint in {run_dir}")
    return ckpt


RESUME_REMEDY = "pass the same --env/--scene settings, --resume-with-new-settings, or use another --run-dir"


def check_resumed_settings(ckpt: Path, infos: dict, current: dict, allow_change: bool = False,
                           remedy: str = RESUME_REMEDY) -> None:
    """Refuse to resume a run whose env or scene settings (``--env``/``--scene``, cfg/*.yaml; ``current``: this run's
    ``settings_infos``) differ from those the checkpoint was trained with, unless ``allow_change`` (then say so);
    checkpoints from before these were saved are resumed unchecked. ``remedy``: what the error tells the user to do."""
    saved = infos.get("env") or {}
    if "env_cfg" not in saved:
        return
    diff = settings_difference(saved_env_settings(saved), saved_env_settings(current))
    if diff is None:
        return
    key, before, now = diff
    if allow_change:
        print(f"--resume-with-new-settings: {ckpt} was trained with {key} = {before!r}, continuing with {now!r}")
        return
    raise ConfigError(f"--resume: {ckpt} was trained with {key} = {before!r}, this run has {now!r}; {remedy}")


def dump_rank_state(out_dir: Path, info: distributed.DistInfo, runner: CrossDexRunner, result: Path | None) -> Path:
    """This rank's final actor, critic and optimizer state, iteration and the files it wrote: ``out_dir/rank<r>.pt``."""
    out_dir.mkdir(parents=True, exist_ok=True)
    state = {"rank": info.rank, "world_size": info.world_size, "pid": os.getpid(),
             "iter": runner.current_learning_iteration,
             **runner.alg.save(), "checkpoints": list(runner.saved_paths),
             "rollout_obs": {k: v.detach().cpu() for k, v in runner.alg.storage.observations.items()},
             "result_path": None if result is None else str(result)}
    path = out_dir / f"rank{info.rank}.pt"
    torch.save(state, path)
    return path


def main(argv: list[str] | None = None) -> dict:
    args = parse_args(argv)
    info = distributed.dist_info()
    args.device = distributed.rank_device(args.device, info)
    backend = distributed.check_backend(args.dist_backend or distributed.default_backend(args.device), args.device)
    hands = resolve_hands(args.hands)
    run_dir = args.run_dir or output_dir("teacher", args.object)
    created = info.is_main and not run_dir.exists()
    if info.is_main:
        run_dir.mkdir(parents=True, exist_ok=True)
    seed = distributed.rank_seed(args.seed, info)
    torch.manual_seed(seed)
    t0 = time.time()
    distributed.init_distributed(args.device, backend)
    try:
        return train_and_evaluate(args, info, hands, run_dir, seed, backend, t0)
    except BaseException:
        if created and not any(run_dir.iterdir()):  # a run that failed before writing anything leaves no folder
            run_dir.rmdir()
        raise
    finally:
        distributed.cleanup()


def train_and_evaluate(args: argparse.Namespace, info: distributed.DistInfo, hands: list[str], run_dir: Path,
                       seed: int, backend: str, t0: float) -> dict:
    env_cfg, scene_cfg = env_cfgs(args, hands, args.envs, seed=seed)
    ckpt = None
    if args.resume or args.init_from is not None:  # a bad checkpoint or other settings end the run before the env
        ckpt = resume_checkpoint(run_dir) if args.resume else args.init_from
        check_resumed_settings(ckpt, load_checkpoint(ckpt, mmap=True).get("infos") or {},
                               settings_infos(env_cfg, scene_cfg), allow_change=args.resume_with_new_settings)
    env = GraspEnv(env_cfg, scene=scene_cfg)
    train_cfg = load_train_cfg(args.envs, overrides=args.ppo)
    train_cfg["seed"] = seed
    if args.save_interval is not None:
        train_cfg["save_interval"] = args.save_interval
    # Ranks other than 0 get no log dir: rsl-rl gives them no writer, so they write no logs and no checkpoints.
    runner = CrossDexRunner(env, train_cfg, log_dir=str(run_dir) if info.is_main else None, device=args.device)
    runner.run_overrides = {"env_overrides": args.env, "scene_overrides": args.scene, "ppo_overrides": args.ppo,
                            "recipe": args.recipe, "start": args.start}
    if ckpt is not None:
        load_cfg = None if args.resume else {"actor": True, "critic": True, "iteration": True}
        runner.load(str(ckpt), load_cfg, map_location=args.device)
        if info.is_main:
            how = "resumed" if args.resume else "weights taken (fresh optimizer)"
            print(f"{how} from {ckpt} at iteration {runner.current_learning_iteration}")
    t_train = time.time()
    runner.learn_until(args.iters, training_seconds(args.time_limit, args.stop_at, t_train),
                       chunk=train_cfg["save_interval"])
    train_wall = time.time() - t_train
    iterations = runner.current_learning_iteration + 1
    samples = runner.samples_done(iterations)
    trained = runner.alg.save()
    weight_diff = distributed.max_rank_diff([*trained["actor_state_dict"].values(),
                                             *trained["critic_state_dict"].values()])
    if weight_diff > 0.0 and info.is_main:
        print(f"warning: weights differ between ranks by up to {weight_diff:.3g} after training")
    distributed.barrier()
    distributed.cleanup()  # training is over: rank 0 evaluates alone, the other ranks are done
    if not info.is_main:
        if args.dump_rank_state is not None:
            dump_rank_state(args.dump_rank_state, info, runner, None)
        return {"result_path": None, "metrics": {"iterations": iterations}, "run_dir": run_dir}

    policy = runner.get_inference_policy(device=args.device)
    envs_per_hand = args.eval_envs or min(512, max(1, args.envs // len(hands)))
    args.eval_episodes = evaluation_episodes(args.eval_episodes, args.device, envs_per_hand)
    by_start, skipped = evaluate_hands(args, policy, evaluation_hands(args, hands), envs_per_hand, hands)
    by_rule = by_start[args.eval_starts[0]]
    first = by_rule[args.eval_rules[0]]
    success = first["success"]
    artifacts = export_artifacts(args, runner, env, run_dir) if args.record else {}
    metrics = {"object": args.object, "iterations": iterations, "samples": samples, "train_wall_s": round(train_wall, 2),
               "throughput": runner.throughput(),
               "episodes_per_hand": args.eval_episodes, "success": success, "criterion_steps": 30,
               "success_rule": args.eval_rules[0], "fall": first["fall"], "by_success_rule": by_rule,
               "start": args.eval_starts[0], "by_start": by_start,
               "train_hands": hands, "not_evaluated": skipped, "checkpoint": str(latest_checkpoint(run_dir)),
               "run_id": runner.run_id, "artifacts": artifacts}
    if info.is_distributed:
        metrics["rank_weight_max_diff"] = weight_diff
    config = {"object": args.object, "hands": hands, "envs": args.envs, "iters": args.iters, "seed": args.seed,
              "k": env.cfg.num_eigengrasps, "objective": env.cfg.retarget_objective, "device": args.device,
              "method": overrides_from_args(args)[0], **{k: getattr(env.cfg, k) for k in sorted(variant_keys())},
              **runner.run_overrides,
              "world_size": info.world_size, "envs_per_rank": args.envs,
              "dist_backend": backend if info.is_distributed else None,
              "resumed": args.resume, "init_from": None if args.init_from is None else str(args.init_from),
              "ppo": {k: v for k, v in train_cfg.items() if k != "multi_gpu"}}
    path = write_result("teacher_eval", args.object, metrics, config, device=args.device, wall_s=time.time() - t0,
                        out_dir=args.results_dir)
    if args.dump_rank_state is not None:
        dump_rank_state(args.dump_rank_state, info, runner, path)
    for start, rules in by_start.items():
        for rule, r in rules.items():
            print(f"success ({start} start, {rule}): {r['success']}")
    print(f"success: {success}\nresult: {path}")
    return {"result_path": path, "metrics": metrics, "run_dir": run_dir}


if __name__ == "__main__":
    run_command(main)
