"""What a checkpoint remembers of the env it was trained in, and how a later run rebuilds that env."""

from __future__ import annotations

import dataclasses
import os
from typing import Any

from crossdex.config import parse_overrides
from crossdex.envs import GraspEnv, GraspEnvCfg, load_env_cfg
from crossdex.errors import ConfigError, CrossDexError
from crossdex.hands.slots import LABEL_WIDTH
from crossdex.scene.config import RUN_SCENE_KEYS, SceneCfg, load_scene_cfg


# Env settings that belong to one run, not to the trained policy: an evaluation chooses its own (and starts every
# episode from the rest pose: start_state_fraction is a training curriculum; log_every is how often it reports).
RUN_ENV_KEYS = ("num_envs", "hands", "objects", "device", "seed", "success_steps", "allow_standin_retarget",
                "student_obs", "start_state_fraction", "start_state_stages", "log_every")


def env_overrides_option(items: list[str], run_flags: str) -> dict[str, Any]:
    """``--env KEY=VALUE`` items of a run on a pretrained policy (evaluation, finetuning): settings that replace the
    checkpoint's. A key of ``RUN_ENV_KEYS`` is refused (the run has a flag of its own for it, ``run_flags``)."""
    overrides = parse_overrides(items, "--env")
    run_keys = sorted(overrides.keys() & set(RUN_ENV_KEYS))
    if run_keys:
        raise ConfigError(f"--env {run_keys[0]}: a setting of the run itself; use {run_flags}")
    return overrides


def with_env_overrides(settings: dict[str, Any], overrides: dict[str, Any]) -> dict[str, Any]:
    """A checkpoint's env settings with ``--env`` overrides on top, checked: a bad key or value raises
    :class:`ConfigError` here, before any env is built."""
    merged = {**settings, **overrides}
    load_env_cfg(**merged)
    return merged


def plain_settings(cfg: Any) -> dict:
    """A settings dataclass as nested dicts, lists and scalars (what ``torch.load(weights_only=True)`` reads)."""
    def plain(value: Any) -> Any:
        if isinstance(value, dict):
            return {k: plain(v) for k, v in value.items()}
        if isinstance(value, (list, tuple)):
            return [plain(v) for v in value]
        return value
    return plain(dataclasses.asdict(cfg))


def env_infos(env: GraspEnv) -> dict:
    """What a checkpoint must remember to rebuild its env: object, hands, action space (plain types only), plus
    every other env and scene setting it was trained with (``env_cfg``, ``scene_cfg``: ``--env``/``--scene``
    overrides included), so evaluations and DAgger experts run in the same physics and reward."""
    return settings_infos(env.cfg, env.scene)


def settings_infos(cfg: GraspEnvCfg, scene: SceneCfg) -> dict:
    """:func:`env_infos` of the env that ``cfg`` and ``scene`` would build (nothing is built)."""
    env_cfg = {k: v for k, v in plain_settings(cfg).items() if k not in RUN_ENV_KEYS}
    return {"objects": list(cfg.objects), "hands": list(cfg.hands), "action_mode": cfg.action_mode,
            "num_eigengrasps": cfg.num_eigengrasps, "retarget_objective": cfg.retarget_objective,
            "obs_hand_dof": cfg.obs_hand_dof, "obs_embodiment_label": cfg.obs_embodiment_label,
            "obs_mount_offset": cfg.obs_mount_offset, "label_width": LABEL_WIDTH, "env_cfg": env_cfg,
            "scene_cfg": {k: v for k, v in plain_settings(scene).items() if k not in RUN_SCENE_KEYS}}


def checkpoint_env(ckpt: dict, path: str | os.PathLike) -> dict[str, Any]:
    """The env settings a checkpoint was trained with (``infos.env``, written by ``CrossDexRunner``)."""
    saved = (ckpt.get("infos") or {}).get("env")
    if not saved:
        raise CrossDexError(f"checkpoint {path} has no env settings (infos.env); it was not written by crossdex")
    check_label_width(saved, path)
    return saved


def check_label_width(saved: dict, path: str | os.PathLike) -> None:
    """A checkpoint that observed the hand label when it was sized by the registry (before ``label_width`` was
    recorded) cannot take today's fixed-width label: one line saying so."""
    width = saved.get("label_width")
    if saved.get("obs_embodiment_label") and width != LABEL_WIDTH:
        had = "one slot per hand registered when it was trained" if width is None else f"{width} slots"
        raise CrossDexError(f"checkpoint {path} observes the hand label with {had}; the label now has a fixed "
                            f"{LABEL_WIDTH} slots (crossdex.hands.slots), so its policy input does not fit: retrain it")


def saved_env_settings(saved: dict) -> tuple[dict, dict]:
    """``(env settings, scene settings)`` to rebuild the env of a checkpoint's ``infos.env`` for a new run (other
    hands, objects, envs): everything it was trained with where the checkpoint has it, else (older checkpoints) its
    action space and observation flags, with the scene at its defaults."""
    env_cfg = saved.get("env_cfg")
    if env_cfg is None:
        env_cfg = {k: v for k, v in saved.items() if k not in ("objects", "hands")}
    scene_cfg = {k: v for k, v in (saved.get("scene_cfg") or {}).items() if k not in RUN_SCENE_KEYS}
    return dict(env_cfg), scene_cfg


def settings_difference(a: tuple[dict, dict], b: tuple[dict, dict]) -> tuple[str, object, object] | None:
    """The first ``(key, value in a, value in b)`` where two ``(env, scene)`` settings pairs differ (keys read
    ``env.<name>``, ``env.reward.<name>``, ``scene.<name>``), or None if they agree. Only keys both have are
    compared: a setting added to the code after a checkpoint was written is not a difference."""
    def flatten(prefix: str, d: dict) -> dict:
        out = {}
        for k, v in d.items():
            out.update(flatten(f"{prefix}{k}.", v) if isinstance(v, dict) else {f"{prefix}{k}": v})
        return out

    flat_a, flat_b = ({**flatten("env.", env), **flatten("scene.", scene)} for env, scene in (a, b))
    key = next((k for k in sorted(flat_a.keys() & flat_b.keys()) if flat_a[k] != flat_b[k]), None)
    return None if key is None else (key, flat_a[key], flat_b[key])


def env_from_settings(settings: tuple[dict, dict], **run_keys: Any) -> GraspEnv:
    """The env of saved ``(env settings, scene settings)`` (``saved_env_settings``) for a new run: ``run_keys`` are
    this run's own settings (``num_envs``, ``hands``, ``objects``, ``device``, ...) and win over saved ones."""
    env_settings, scene_settings = settings
    return GraspEnv(load_env_cfg(**{**env_settings, **run_keys}), scene=load_scene_cfg(**scene_settings))


def inherited_overrides(pretrained: dict | None, env: dict[str, Any] | None = None,
                        start_state_fraction: float = 0.0, start_stages: list[str] | None = None) -> dict[str, Any]:
    """The training recipe of a run that learns in a pretrained run's env (a finetune, a student): that run's env
    and scene overrides (``infos.overrides`` of its checkpoint) less its own start states, with ``env`` and this
    run's start states on top; ``infos.overrides`` of its checkpoints, ``config`` of its result (the tables' recipe
    column)."""
    before = ((pretrained or {}).get("infos") or {}).get("overrides") or {}
    mine = {k: v for k, v in (before.get("env_overrides") or {}).items() if k not in RUN_ENV_KEYS}
    mine.update(env or {})
    if start_state_fraction:
        mine["start_state_fraction"] = start_state_fraction
        if start_stages is not None:
            mine["start_state_stages"] = list(start_stages)
    return {"env_overrides": mine, "scene_overrides": dict(before.get("scene_overrides") or {}), "ppo_overrides": {},
            "recipe": before.get("recipe")}
