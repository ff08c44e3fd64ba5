"""Finetune a pretrained policy on one (unseen) hand: PPO + beta * KL(pi || pi0) (``crossdex finetune``,
``make finetune HAND=leap``).

The env (action space, observation flags, k, retarget objective) is the one the checkpoint was trained with; the
hand is the run's. The method names the pretraining method and is checked against the checkpoint (default:
inferred from it); ``no_pretrain`` trains the same env from a random initialisation with beta = 0 (the checkpoint
then only supplies the env settings, and may be left out for CrossDex's). pi0 is a frozen copy of the pretrained
actor (:mod:`crossdex.rl.kl_ppo`); checkpoints (atomic, ``model_<iter>.pt``) keep it, so a resumed run continues
with the same anchor. A missing retarget network of the hand is trained first (``crossdex.retarget.training``)
unless stand-in nets are allowed. Ends with a deterministic 30-step-criterion evaluation and a ``finetune_eval``
JSON.

Env overrides replace settings of the pretrained env for training and evaluation (e.g. a bent-elbow
``arm_rest_pose``); the result records them (``config.finetune_env_overrides``) and the checkpoints keep them. The
run's recipe (``config.env_overrides``, the tables' recipe column) is the pretrained run's with these on top. Start
states: :mod:`crossdex.rl.start_state_options`.
"""

from __future__ import annotations

import sys
import time
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import torch

from crossdex.config import from_dict, read_yaml
from crossdex.envs import GraspEnv, load_env_cfg
from crossdex.errors import ConfigError, CrossDexError
from crossdex.hands import load_hand
from crossdex.paths import CFG_DIR, output_dir
from crossdex.results import write_result
from crossdex.rl.baselines import infer_method, method_names, method_overrides
from crossdex.rl.checkpoint import load_checkpoint
from crossdex.rl.config import load_train_cfg
from crossdex.rl.evaluate import evaluate_outcomes, evaluation_episodes
from crossdex.rl.env_settings import (checkpoint_env, env_from_settings, env_infos, inherited_overrides,
                                      saved_env_settings, with_env_overrides)
from crossdex.rl.run_settings import RunSettings
from crossdex.rl.runner import CrossDexRunner, training_seconds
from crossdex.rl.start_state_options import StartStateOptions
from crossdex.rl.train_teacher import check_resumed_settings, latest_checkpoint

NO_PRETRAIN = "no_pretrain"
ALGORITHM = "crossdex.rl.kl_ppo:KLRegularizedPPO"


@dataclass(frozen=True)
class FinetuneCfg:
    """``cfg/finetune.yaml``."""

    kl_coef: float = 0.1
    iterations: int = 500
    load_critic: bool = True


def load_finetune_cfg() -> FinetuneCfg:
    return from_dict(FinetuneCfg, read_yaml(CFG_DIR / "finetune.yaml"), where="cfg/finetune.yaml")


class FinetuneRunner(CrossDexRunner):
    """:class:`CrossDexRunner` whose checkpoints also carry the finetuning settings (``infos["finetune"]``)."""

    def __init__(self, env: GraspEnv, train_cfg: dict, finetune_infos: dict, log_dir: str | None = None,
                 device: str = "cpu") -> None:
        self.finetune_infos = finetune_infos
        super().__init__(env, train_cfg, log_dir=log_dir, device=device)

    def save(self, path: str, infos: dict | None = None) -> None:
        super().save(path, {"finetune": self.finetune_infos, **(infos or {})})


@dataclass(frozen=True, kw_only=True)
class FinetuneSettings(RunSettings):
    """One finetuning run (``crossdex finetune``'s options); ``kl_coef`` None: cfg/finetune.yaml's, ``iters`` None:
    its ``iterations``; ``env``: overrides of the pretrained env's settings, checked."""

    hand: str
    from_ckpt: Path | None = None
    object: str | None = None
    method: str | None = None
    kl_coef: float | None = None
    iters: int | None = None
    envs: int = 8192
    eval_rules: tuple[str, ...] = ("consecutive",)
    env: dict[str, Any] = field(default_factory=dict)
    start_states: StartStateOptions = StartStateOptions()


def resolve_method(method: str | None, saved_env: dict | None, path: Path | None) -> str:
    """The pretraining method: ``--method`` checked against the checkpoint, or inferred from it."""
    if method == NO_PRETRAIN:
        return method
    if saved_env is None:
        raise ConfigError(f"--method {method or 'crossdex'} finetunes a pretrained policy: pass --from CKPT "
                          f"(or --method {NO_PRETRAIN})")
    found = infer_method(saved_env)
    if found is None:
        raise ConfigError(f"checkpoint {path}: its env settings match no method of cfg/baselines.yaml "
                          f"({', '.join(method_names())})")
    if method is not None and method != found:
        mine = {k: saved_env.get(k) for k in method_overrides(method)}
        raise ConfigError(f"checkpoint {path} was trained as {found} ({mine}), not --method {method}")
    return found


def env_settings(saved_env: dict | None) -> tuple[dict[str, Any], dict[str, Any]]:
    """Env and scene settings shared with the pretrained policy (all it was trained with but hands and objects)."""
    if saved_env is None:
        return method_overrides("crossdex"), {}
    return saved_env_settings(saved_env)


def resolve_objects_arg(spec: str | None, saved_env: dict | None) -> list[str]:
    if spec is None:
        if saved_env is None:
            raise ConfigError("--object is needed when there is no --from checkpoint to take the objects from")
        return list(saved_env["objects"])
    from crossdex.objects.catalog import resolve_scene_objects

    return resolve_scene_objects(spec)


def ensure_retarget_net(hand: str, settings: dict[str, Any], allow_standin: bool) -> None:
    """Train ``hand``'s retarget network (``crossdex.retarget.training``) if eigengrasp actions need it and none is
    usable (none built here, none shipped in models/retarget, or only ones built from other inputs)."""
    if allow_standin or settings.get("action_mode", "eigengrasp") != "eigengrasp":
        return
    from crossdex.retarget.network import find_retarget_net
    from crossdex.retarget.training import RetargetSettings, train_nets

    defaults = load_env_cfg()
    k = int(settings.get("num_eigengrasps", defaults.num_eigengrasps))
    objective = str(settings.get("retarget_objective", defaults.retarget_objective))
    choice = find_retarget_net(hand, k, objective)
    if choice.weights is not None:
        return
    print(f"no usable retarget network for {hand} (k={k}, {objective}: {choice.reason}): training it first", flush=True)
    try:
        train_nets(RetargetSettings(hand=hand, k=k, objective=objective))
        rc = 0
    except CrossDexError as exc:
        print(f"error: {exc}", file=sys.stderr)
        rc = 2
    if rc != 0 or find_retarget_net(hand, k, objective).weights is None:
        raise CrossDexError(f"training the retarget network of {hand} failed (exit {rc}); "
                            f"run `make retarget HAND={hand}` and see its output")


def finetune_train_cfg(num_envs: int, kl_coef: float, seed: int, save_interval: int | None) -> dict:
    """cfg/ppo.yaml with the KL-regularised PPO as the algorithm."""
    cfg = load_train_cfg(num_envs)
    cfg["algorithm"]["class_name"] = ALGORITHM
    cfg["algorithm"]["kl_coef"] = kl_coef
    cfg["seed"] = seed
    if save_interval is not None:
        cfg["save_interval"] = save_interval
    return cfg


def resume(runner: FinetuneRunner, run_dir: Path, device: str) -> Path:
    """Load the newest checkpoint of ``run_dir`` (weights, optimizer, iteration, prior) and check it matches: the
    same hand, method, beta and env settings (``--env``)."""
    ckpt = latest_checkpoint(run_dir)
    if ckpt is None:
        raise CrossDexError(f"--resume: no model_<iter>.pt checkpoint in {run_dir}")
    infos = runner.load(str(ckpt), map_location=device) or {}
    check_resumed_settings(ckpt, infos, env_infos(runner.env),
                           remedy="pass the same --env settings or use another --run-dir")
    before = infos.get("finetune") or {}
    mine = runner.finetune_infos
    for key in ("hand", "method", "kl_coef"):
        if before.get(key) != mine[key]:
            raise ConfigError(f"--resume: {ckpt} was finetuned with {key}={before.get(key)!r}, "
                              f"this run has {mine[key]!r}; use another --run-dir")
    print(f"resumed from {ckpt} at iteration {runner.current_learning_iteration}")
    return ckpt


def run_tag(hand: str, method: str, objects: list[str]) -> str:
    return f"{hand}-{method}-{objects[0] if len(objects) == 1 else f'{len(objects)}obj'}"


@dataclass(frozen=True)
class Plan:
    """What a finetuning run will do, resolved from the flags and the pretrained checkpoint."""

    method: str
    kl_coef: float
    objects: list[str]
    settings: dict[str, Any]
    scene_settings: dict[str, Any]
    run_dir: Path
    pretrained: dict | None  # the --from checkpoint
    pretrained_hands: list[str]

    @property
    def from_pretrained(self) -> bool:
        return self.method != NO_PRETRAIN


def plan(s: FinetuneSettings, fcfg: FinetuneCfg) -> Plan:
    load_hand(s.hand)  # an unknown hand fails before anything is loaded
    pre = load_checkpoint(s.from_ckpt, map_location=s.device) if s.from_ckpt else None
    saved_env = checkpoint_env(pre, s.from_ckpt) if pre is not None else None
    method = resolve_method(s.method, saved_env, s.from_ckpt)
    if method == NO_PRETRAIN and s.kl_coef:
        raise ConfigError(f"--kl-coef {s.kl_coef}: {NO_PRETRAIN} has no pretrained policy to stay close to")
    kl_coef = 0.0 if method == NO_PRETRAIN else (fcfg.kl_coef if s.kl_coef is None else s.kl_coef)
    if kl_coef < 0:
        raise ConfigError(f"--kl-coef {kl_coef} must be >= 0")
    objects = resolve_objects_arg(s.object, saved_env)
    run_dir = s.run_dir or output_dir("finetune") / run_tag(s.hand, method, objects)
    hands = list(saved_env["hands"]) if saved_env and method != NO_PRETRAIN else []
    settings, scene_settings = env_settings(saved_env)
    settings = with_env_overrides(settings, s.env)  # a bad one fails before anything is built
    return Plan(method, kl_coef, objects, settings, scene_settings, run_dir, pre, hands)


def make_env(s: FinetuneSettings, p: Plan, num_envs: int, evaluation: bool = False,
             **overrides: Any) -> GraspEnv:
    """The training env or, with ``evaluation``, an evaluation env (start states: ``s.start_states``)."""
    return env_from_settings((p.settings, p.scene_settings), num_envs=num_envs, hands=[s.hand], objects=p.objects,
                             device=s.device, seed=s.seed, allow_standin_retarget=s.allow_standin_retarget,
                             **s.start_states.settings(evaluation), **overrides)


def finetune(s: FinetuneSettings) -> dict:
    """Finetune, evaluate and write the result; returns its path, metrics and the run folder."""
    fcfg = load_finetune_cfg()
    if s.iters is None:
        s = replace(s, iters=fcfg.iterations)
    t0 = time.time()
    p = plan(s, fcfg)
    p.run_dir.mkdir(parents=True, exist_ok=True)
    ensure_retarget_net(s.hand, p.settings, s.allow_standin_retarget)

    torch.manual_seed(s.seed)
    env = make_env(s, p, s.envs)
    train_cfg = finetune_train_cfg(s.envs, p.kl_coef, s.seed, s.save_interval)
    infos = {"hand": s.hand, "method": p.method, "kl_coef": p.kl_coef,
             "from": None if s.from_ckpt is None else str(s.from_ckpt)}
    runner = FinetuneRunner(env, train_cfg, infos, log_dir=str(p.run_dir), device=s.device)
    load_critic = fcfg.load_critic and p.from_pretrained
    runner.run_overrides = inherited_overrides(p.pretrained, s.env, s.start_states.fraction,
                                               s.start_states.stages)
    if s.resume:
        resume(runner, p.run_dir, s.device)
    elif p.from_pretrained:
        if load_critic and "critic_state_dict" not in p.pretrained:
            print(f"{s.from_ckpt} holds an actor alone (a compact model): the critic starts fresh")
            load_critic = False
        runner.alg.load(p.pretrained, {"actor": True, "critic": load_critic}, strict=True)
        runner.alg.reset_prior()
    kl_before = runner.alg.prior_kl(env.get_observations())
    t_train = time.time()
    runner.learn_until(s.iters, training_seconds(s.time_limit, s.stop_at, t_train),
                       chunk=train_cfg["save_interval"])
    train_wall = time.time() - t_train
    kl_after = runner.alg.prior_kl(env.get_observations())
    iterations = runner.current_learning_iteration + 1

    policy = runner.get_inference_policy(device=s.device)
    separate = s.start_states.eval_from_start_states or (s.eval_envs is not None and s.eval_envs != s.envs)
    eval_env = make_env(s, p, s.eval_envs or s.envs, evaluation=True, success_steps=30) if separate else env
    s = replace(s, eval_episodes=evaluation_episodes(s.eval_episodes, s.device, eval_env.num_envs))
    by_rule = {rule: evaluate_outcomes(eval_env, policy, s.eval_episodes, criterion_steps=30, success_rule=rule,
                                       rest_pose=not s.start_states.eval_from_start_states) for rule in s.eval_rules}
    scored = {rule: {key: {h: r[key] for h, r in outcome.items()} for key in ("success", "fall")}
              for rule, outcome in by_rule.items()}
    success = scored[s.eval_rules[0]]["success"]
    metrics = {"hand": s.hand, "method": p.method, "from": infos["from"], "objects": p.objects,
               "iterations": iterations, "samples": runner.samples_done(iterations),
               "train_wall_s": round(train_wall, 2), "episodes_per_hand": s.eval_episodes, "success": success,
               "fall": scored[s.eval_rules[0]]["fall"], "success_rule": s.eval_rules[0],
               "by_success_rule": scored, "criterion_steps": 30, "kl_coef": p.kl_coef,
               "kl_to_pretrained": {"before": kl_before, "after": kl_after} if p.from_pretrained else None,
               "pretrained_hands": p.pretrained_hands, "checkpoint": str(latest_checkpoint(p.run_dir)),
               "run_id": runner.run_id}
    config = {"hand": s.hand, "objects": p.objects, "envs": s.envs, "iters": s.iters, "seed": s.seed,
              "device": s.device, "method": p.method, "from": infos["from"], "kl_coef": p.kl_coef,
              "load_critic": load_critic, "resumed": s.resume, **p.settings,
              "k": env.cfg.num_eigengrasps, "objective": env.cfg.retarget_objective,
              "mount_noise_std": env.cfg.mount_noise_std, **s.start_states.config(),
              **({"finetune_env_overrides": s.env} if s.env else {}), **runner.run_overrides,
              "ppo": {k: v for k, v in train_cfg.items() if k != "multi_gpu"}}
    kind, what = s.start_states.result_name("finetune_eval", run_tag(s.hand, p.method, p.objects), "finetune")
    path = write_result(kind, what, metrics, config,
                        device=s.device, wall_s=time.time() - t0, out_dir=s.results_dir)
    print(f"success ({s.eval_rules[0]}): {success}")
    if p.from_pretrained:
        print(f"KL(pi || pi0): {kl_before:.4g} -> {kl_after:.4g}")
    print(f"result: {path}")
    return {"result_path": path, "metrics": metrics, "run_dir": p.run_dir}

