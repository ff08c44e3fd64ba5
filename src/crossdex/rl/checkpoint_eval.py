"""Evaluate a checkpoint on any hands, unseen ones included (``crossdex eval``, ``make eval CKPT=...``).

The checkpoint's env settings (objects, action space, observation flags) are read from the checkpoint itself; the
settings' ``object`` overrides the object(s). Teachers (``model_<iter>.pt``) write a ``teacher_eval`` JSON with the
success rate per hand; students (``student_<iter>.pt``) a ``student_eval`` JSON per hand and object. From captured
start states (a diagnostic) the result is a ``grasp_start_eval`` JSON, and with env overrides the result names the
changes (``config.eval_env_overrides``); both are kept out of the tables.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from crossdex.envs import GraspEnv
from crossdex.envs.config import OWN_START, start_settings
from crossdex.envs.start_states import bank_summary
from crossdex.errors import CrossDexError
from crossdex.hands import resolve_hands
from crossdex.objects.catalog import resolve_scene_objects
from crossdex.results import write_result
from crossdex.rl.checkpoint import checkpoint_run_id, load_checkpoint
from crossdex.rl.config import load_train_cfg
from crossdex.rl.dagger import student_policy_from_checkpoint
from crossdex.rl.evaluate import check_evaluated, evaluate_by_object, evaluation_episodes
from crossdex.rl.env_settings import checkpoint_env, env_from_settings, saved_env_settings, with_env_overrides
from crossdex.rl.runner import CrossDexRunner


def policy_from_checkpoint(ckpt: dict, env: GraspEnv, device: str):
    """The deterministic actor of ``ckpt`` for ``env`` (observation and action sizes must match)."""
    runner = CrossDexRunner(env, load_train_cfg(env.num_envs), log_dir=None, device=device)
    runner.alg.load(ckpt, {"actor": True}, strict=True)
    return runner.get_inference_policy(device=device)


@dataclass(frozen=True)
class EvalSettings:
    """One evaluation: the checkpoint, hands ('all', 'train', 'test' or a list), objects (None: the checkpoint's),
    envs and episodes per hand, the start (``start``: own or a name of cfg/starts.yaml; ``start_stages``: captured
    stages, None for the rest pose), success rule, env overrides and where the result goes."""

    ckpt: Path
    hands: str = "all"
    object: str | None = None
    envs_per_hand: int = 128
    episodes: int | None = None
    device: str = "cpu"
    seed: int = 1
    allow_standin_retarget: bool = False
    start_stages: tuple[str, ...] | None = None
    success_rule: str = "consecutive"
    start: str = OWN_START
    env_overrides: dict[str, Any] = field(default_factory=dict)
    results_dir: Path | None = None

    @property
    def from_start_states(self) -> bool:
        return self.start_stages is not None


def evaluate_checkpoint(s: EvalSettings) -> dict:
    """Score the checkpoint per hand and object, write the result JSON; returns its path and metrics."""
    stages, env_overrides, start = s.start_stages, s.env_overrides, start_settings(s.start)
    t0 = time.time()
    ckpt = load_checkpoint(s.ckpt, map_location=s.device)
    saved = checkpoint_env(ckpt, s.ckpt)
    is_student = "student_state_dict" in ckpt
    if s.object:
        objects = resolve_scene_objects(s.object)
    else:
        objects = list(saved["objects"])
    if not is_student:
        objects = objects[:1]  # a teacher is scored on one object
    env_keys, scene_keys = saved_env_settings(saved)  # the physics and reward it was trained in
    env_keys = with_env_overrides(env_keys, env_overrides)  # a bad one ends the run here, not as a skipped hand
    settings = env_keys, scene_keys
    per_object, skipped, banks = {o: {} for o in objects}, {}, {}
    episodes = evaluation_episodes(s.episodes, s.device, max(s.envs_per_hand, len(objects)))
    hands = resolve_hands(s.hands)
    for hand in hands:
        try:
            env = env_from_settings(settings, num_envs=max(s.envs_per_hand, len(objects)), hands=[hand],
                                    objects=objects, device=s.device, seed=s.seed, success_steps=30,
                                    student_obs=is_student, allow_standin_retarget=s.allow_standin_retarget,
                                    start_state_fraction=1.0 if s.from_start_states else 0.0,
                                    start_state_stages=stages)
        except CrossDexError as exc:
            skipped[hand] = str(exc)
            print(f"{hand}: skipped ({exc})")
            continue
        if s.from_start_states:
            banks[hand] = {o: bank_summary(o, hand) for o in objects}
        policy = (student_policy_from_checkpoint(ckpt, s.device) if is_student
                  else policy_from_checkpoint(ckpt, env, s.device))
        with env.start_distribution(start):
            rates = evaluate_by_object(env, policy, episodes, 30, rest_pose=not s.from_start_states,
                                       success_rule=s.success_rule)
        for obj, rate in rates[hand].items():
            per_object[obj][hand] = rate
        print(f"{hand}: success {[round(per_object[o][hand], 3) for o in objects]} on {objects}")
        env.close()
    check_evaluated(hands, skipped)
    success = {h: sum(per_object[o][h] for o in objects) / len(objects)
               for h in hands if h not in skipped}
    common = {"iterations": int(ckpt["iter"]) + 1, "episodes_per_hand": episodes, "success": success,
              "criterion_steps": 30, "success_rule": s.success_rule, "start": s.start,
              "train_hands": saved["hands"],
              "not_evaluated": skipped, "checkpoint": str(s.ckpt), "run_id": checkpoint_run_id(ckpt)}
    config = {"ckpt": str(s.ckpt), "hands": s.hands, "envs_per_hand": s.envs_per_hand, "seed": s.seed,
              "from_start_states": s.from_start_states, **env_keys, "scene": scene_keys,
              **(ckpt.get("infos") or {}).get("overrides", {})}  # the training recipe, where the checkpoint has it
    if env_overrides:
        config["eval_env_overrides"] = env_overrides
    if banks:
        config["start_state_banks"], config["start_state_stages"] = banks, list(stages)
    if is_student:
        one = objects[0] if len(objects) == 1 else f"{len(objects)}obj"
        what = f"student-{one}-eval" if s.from_start_states else f"{len(objects)}obj-eval"
        metrics = {"objects": objects, "success_per_object": per_object, **common}
    else:
        what = f"{objects[0]}-eval"
        metrics = {"object": objects[0], **common}
    kind = "grasp_start_eval" if s.from_start_states else ("student_eval" if is_student else "teacher_eval")
    path = write_result(kind, what, metrics, config, device=s.device, wall_s=time.time() - t0,
                        out_dir=s.results_dir)
    print(f"result: {path}")
    return {"result_path": path, "metrics": metrics}

