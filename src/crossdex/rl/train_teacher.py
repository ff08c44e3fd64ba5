"""Train a state-based PPO teacher for one object with several hands (``crossdex teacher``, ``make teacher OBJ=...``).

Checkpoints (``model_<iter>.pt``, atomic) and tensorboard logs go to the run folder; a resumed run continues from
the newest checkpoint there (iteration counter and optimizer state restored). At the end the policy is evaluated
deterministically with the 30-step success criterion on the training hands and, zero-shot, on the unseen hands,
and a ``teacher_eval`` result JSON is written. Under torchrun every rank trains with its own envs (seed + rank);
rank 0 alone logs, checkpoints, evaluates and writes the result (docs/multi-gpu.md).
"""

from __future__ import annotations

import os
import time
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import torch

from crossdex.envs import GraspEnv, GraspEnvCfg, load_env_cfg
from crossdex.envs.config import OWN_START, start_settings, start_values
from crossdex.errors import ConfigError, CrossDexError
from crossdex.hands import resolve_hands, test_hand_names
from crossdex.objects.catalog import object_info
from crossdex.paths import output_dir
from crossdex.results import write_result
from crossdex.rl import distributed
from crossdex.rl.baselines import method_env_overrides, variant_keys
from crossdex.rl.checkpoint import load_checkpoint, newest_checkpoint
from crossdex.rl.config import load_recipe, load_train_cfg
from crossdex.rl.evaluate import check_evaluated, evaluate_outcomes, evaluation_episodes
from crossdex.rl.recording import image_strip, rollout, write_mcap
from crossdex.rl.env_settings import saved_env_settings, settings_difference, settings_infos
from crossdex.rl.run_settings import RunSettings
from crossdex.rl.runner import CrossDexRunner, training_seconds
from crossdex.scene.config import SceneCfg, load_scene_cfg


def latest_checkpoint(run_dir: Path) -> Path | None:
    """The newest teacher checkpoint ``model_<iter>.pt`` in ``run_dir`` (None if there is none)."""
    return newest_checkpoint(run_dir, "model")


@dataclass(frozen=True, kw_only=True)
class TeacherSettings(RunSettings):
    """One teacher run (``crossdex teacher``'s options; docs/training.md's table says what each does). ``env``,
    ``scene`` and ``ppo`` are the overrides as applied: the recipe's, the start's and the run's own
    (:func:`run_overrides`); ``ablations`` the ablation knobs set (``--k``, ``--objective``, ...)."""

    object: str
    hands: str = "train"
    envs: int = 8192
    iters: int = 1000
    init_from: Path | None = None
    resume_with_new_settings: bool = False
    eval_hands: str = "train+test"
    eval_rules: tuple[str, ...] = ("consecutive", "forced_lift")
    eval_starts: tuple[str, ...] = (OWN_START, "official")
    action_mode: str = "eigengrasp"
    recipe: str | None = None
    start: str = OWN_START
    env: dict[str, Any] = field(default_factory=dict)
    scene: dict[str, Any] = field(default_factory=dict)
    ppo: dict[str, Any] = field(default_factory=dict)
    method: str | None = None
    ablations: dict[str, str] = field(default_factory=dict)
    record: bool = True
    record_steps: int | None = None
    dist_backend: str | None = None
    dump_rank_state: Path | None = None

    def method_overrides(self) -> tuple[str, dict[str, Any]]:
        """(method, env overrides) of ``method``, ``ablations`` and ``action_mode``."""
        return method_env_overrides(self.method, self.action_mode, self.ablations)


def run_overrides(recipe: str | None, start: str, env: dict[str, Any], scene: dict[str, Any], ppo: dict[str, Any]
                  ) -> tuple[dict[str, Any], dict[str, Any], dict[str, Any]]:
    """The env, scene and ppo overrides of a run: ``recipe``'s (cfg/recipes/), then ``start``'s (cfg/starts.yaml),
    then the run's own; a bad recipe, start or ppo key raises :class:`ConfigError` before any env is built."""
    loaded = load_recipe(recipe) if recipe is not None else {"env": {}, "scene": {}, "ppo": {}}
    env = {**loaded["env"], **start_settings(start), **env}
    scene, ppo = {**loaded["scene"], **scene}, {**loaded["ppo"], **ppo}
    load_train_cfg(1, overrides=ppo)
    return env, scene, ppo


def check_names(s: TeacherSettings) -> None:
    """An unknown object (or a missing mesh) or evaluation hand fails here, before any hand is loaded."""
    if s.object != "box":
        object_info(s.object)
    if s.eval_hands not in ("train", "train+test"):
        resolve_hands(s.eval_hands)


def env_cfgs(s: TeacherSettings, hands: list[str], num_envs: int, success_steps: int = 60,
             seed: int | None = None, evaluation: bool = False) -> tuple[GraspEnvCfg, SceneCfg]:
    """The env and scene settings of :func:`make_env` (checked, nothing built)."""
    overrides = {**s.method_overrides()[1], **s.env}
    if evaluation:
        overrides["start_state_fraction"] = 0.0
    cfg = load_env_cfg(num_envs=num_envs, hands=hands, objects=[s.object], device=s.device,
                       seed=s.seed if seed is None else seed,
                       success_steps=success_steps, allow_standin_retarget=s.allow_standin_retarget, **overrides)
    return cfg, load_scene_cfg(**s.scene)


def make_env(s: TeacherSettings, hands: list[str], num_envs: int, success_steps: int = 60,
             seed: int | None = None, evaluation: bool = False) -> GraspEnv:
    """The training env, or with ``evaluation`` one without start states (every episode from the rest pose)."""
    cfg, scene = env_cfgs(s, hands, num_envs, success_steps, seed, evaluation)
    return GraspEnv(cfg, scene=scene)


def evaluation_hands(eval_hands: str, train_hands: list[str]) -> list[str]:
    """The hands of a final evaluation: ``train``, ``train+test`` (the training hands, then the unseen ones) or a
    list."""
    if eval_hands == "train":
        return train_hands
    if eval_hands == "train+test":
        return train_hands + [h for h in test_hand_names() if h not in train_hands]
    return resolve_hands(eval_hands)


def evaluate_hands(s: TeacherSettings, policy, hands: list[str], envs_per_hand: int, train_hands: list[str]
                   ) -> tuple[dict[str, dict[str, dict[str, dict[str, float]]]], dict[str, str]]:
    """Success and fall rate per start distribution (``s.eval_starts``), success rule (``s.eval_rules``) and
    hand, 30-step criterion: ``{start: {rule: {"success": {hand: rate}, "fall": {hand: rate}}}}``; a test hand whose
    env cannot be built (no retarget net) is reported instead, a training hand that cannot be is an error."""
    by_start = {start: {rule: {"success": {}, "fall": {}} for rule in s.eval_rules} for start in s.eval_starts}
    skipped = {}
    for hand in hands:  # one env per hand keeps a missing retarget net from blocking the others
        try:
            eval_env = make_env(s, [hand], envs_per_hand, success_steps=30, evaluation=True)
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
                        scored[values, rule] = evaluate_outcomes(eval_env, policy, s.eval_episodes,
                                                                 criterion_steps=30, success_rule=rule)
                    for key, per_hand in rates.items():
                        per_hand[hand] = scored[values, rule][hand][key]
        eval_env.close()
    check_evaluated(hands, skipped, required=tuple(train_hands))
    return by_start, skipped


def export_artifacts(s: TeacherSettings, runner: CrossDexRunner, env: GraspEnv, run_dir: Path) -> dict[str, str]:
    """ONNX actor, an MCAP rollout of one episode per hand and an image strip, next to the checkpoints."""
    out = {}
    runner.export_policy_to_onnx(str(run_dir), "policy.onnx")
    out["onnx"] = str(run_dir / "policy.onnx")
    policy = runner.get_inference_policy(device=s.device)
    frames = rollout(env, policy, s.record_steps or env.max_episode_length)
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


def train(s: TeacherSettings) -> dict:
    """Train, evaluate and write the result; returns its path, metrics and the run folder (rank 0's)."""
    info = distributed.dist_info()
    s = replace(s, device=distributed.rank_device(s.device, info))
    backend = distributed.check_backend(s.dist_backend or distributed.default_backend(s.device), s.device)
    hands = resolve_hands(s.hands)
    run_dir = s.run_dir or output_dir("teacher", s.object)
    created = info.is_main and not run_dir.exists()
    if info.is_main:
        run_dir.mkdir(parents=True, exist_ok=True)
    seed = distributed.rank_seed(s.seed, info)
    torch.manual_seed(seed)
    t0 = time.time()
    distributed.init_distributed(s.device, backend)
    try:
        return train_and_evaluate(s, info, hands, run_dir, seed, backend, t0)
    except BaseException:
        if created and not any(run_dir.iterdir()):  # a run that failed before writing anything leaves no folder
            run_dir.rmdir()
        raise
    finally:
        distributed.cleanup()


def train_and_evaluate(s: TeacherSettings, info: distributed.DistInfo, hands: list[str], run_dir: Path,
                       seed: int, backend: str, t0: float) -> dict:
    env_cfg, scene_cfg = env_cfgs(s, hands, s.envs, seed=seed)
    ckpt = None
    if s.resume or s.init_from is not None:  # a bad checkpoint or other settings end the run before the env
        ckpt = resume_checkpoint(run_dir) if s.resume else s.init_from
        check_resumed_settings(ckpt, load_checkpoint(ckpt, mmap=True).get("infos") or {},
                               settings_infos(env_cfg, scene_cfg), allow_change=s.resume_with_new_settings)
    env = GraspEnv(env_cfg, scene=scene_cfg)
    train_cfg = load_train_cfg(s.envs, overrides=s.ppo)
    train_cfg["seed"] = seed
    if s.save_interval is not None:
        train_cfg["save_interval"] = s.save_interval
    # Ranks other than 0 get no log dir: rsl-rl gives them no writer, so they write no logs and no checkpoints.
    runner = CrossDexRunner(env, train_cfg, log_dir=str(run_dir) if info.is_main else None, device=s.device)
    runner.run_overrides = {"env_overrides": s.env, "scene_overrides": s.scene, "ppo_overrides": s.ppo,
                            "recipe": s.recipe, "start": s.start}
    if ckpt is not None:
        load_cfg = None if s.resume else {"actor": True, "critic": True, "iteration": True}
        runner.load(str(ckpt), load_cfg, map_location=s.device)
        if info.is_main:
            how = "resumed" if s.resume else "weights taken (fresh optimizer)"
            print(f"{how} from {ckpt} at iteration {runner.current_learning_iteration}")
    t_train = time.time()
    runner.learn_until(s.iters, training_seconds(s.time_limit, s.stop_at, t_train),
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
        if s.dump_rank_state is not None:
            dump_rank_state(s.dump_rank_state, info, runner, None)
        return {"result_path": None, "metrics": {"iterations": iterations}, "run_dir": run_dir}

    policy = runner.get_inference_policy(device=s.device)
    envs_per_hand = s.eval_envs or min(512, max(1, s.envs // len(hands)))
    s = replace(s, eval_episodes=evaluation_episodes(s.eval_episodes, s.device, envs_per_hand))
    by_start, skipped = evaluate_hands(s, policy, evaluation_hands(s.eval_hands, hands), envs_per_hand, hands)
    by_rule = by_start[s.eval_starts[0]]
    first = by_rule[s.eval_rules[0]]
    success = first["success"]
    artifacts = export_artifacts(s, runner, env, run_dir) if s.record else {}
    metrics = {"object": s.object, "iterations": iterations, "samples": samples, "train_wall_s": round(train_wall, 2),
               "throughput": runner.throughput(),
               "episodes_per_hand": s.eval_episodes, "success": success, "criterion_steps": 30,
               "success_rule": s.eval_rules[0], "fall": first["fall"], "by_success_rule": by_rule,
               "start": s.eval_starts[0], "by_start": by_start,
               "train_hands": hands, "not_evaluated": skipped, "checkpoint": str(latest_checkpoint(run_dir)),
               "run_id": runner.run_id, "artifacts": artifacts}
    if info.is_distributed:
        metrics["rank_weight_max_diff"] = weight_diff
    config = {"object": s.object, "hands": hands, "envs": s.envs, "iters": s.iters, "seed": s.seed,
              "k": env.cfg.num_eigengrasps, "objective": env.cfg.retarget_objective, "device": s.device,
              "method": s.method_overrides()[0], **{k: getattr(env.cfg, k) for k in sorted(variant_keys())},
              **runner.run_overrides,
              "world_size": info.world_size, "envs_per_rank": s.envs,
              "dist_backend": backend if info.is_distributed else None,
              "resumed": s.resume, "init_from": None if s.init_from is None else str(s.init_from),
              "ppo": {k: v for k, v in train_cfg.items() if k != "multi_gpu"}}
    path = write_result("teacher_eval", s.object, metrics, config, device=s.device, wall_s=time.time() - t0,
                        out_dir=s.results_dir)
    if s.dump_rank_state is not None:
        dump_rank_state(s.dump_rank_state, info, runner, path)
    for start, rules in by_start.items():
        for rule, r in rules.items():
            print(f"success ({start} start, {rule}): {r['success']}")
    print(f"success: {success}\nresult: {path}")
    return {"result_path": path, "metrics": metrics, "run_dir": run_dir}

