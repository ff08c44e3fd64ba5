"""Teacher registry for distillation: which checkpoint is the expert of each object, and their batched actions.

Sources, in order: an explicit ``object: checkpoint`` mapping (``cfg/experts.yaml``, paths relative to the repo
root or absolute), then the newest ``model_<iter>.pt`` under ``<runs>/<object>/`` (``runs/teacher`` by default,
where ``make teacher`` writes), then the teacher that ``models/`` ships for the object. An object with none is
refused, naming the objects that lack a teacher.
"""

from __future__ import annotations

from pathlib import Path

import torch
from rsl_rl.models import MLPModel
from tensordict import TensorDict

from crossdex.config import read_yaml
from crossdex.errors import ConfigError
from crossdex.paths import CFG_DIR, REPO_ROOT, output_dir
from crossdex.rl.checkpoint import load_checkpoint, newest_checkpoint
from crossdex.rl.config import load_train_cfg
from crossdex.shipped import shipped_teacher

# Env settings a teacher and the student env must share (the policy observation and the action space).
SHARED_ENV_KEYS = ("action_mode", "num_eigengrasps", "retarget_objective", "obs_hand_dof", "obs_embodiment_label",
                   "obs_mount_offset")


def find_experts(objects: list[str], registry: Path | None = None, runs: Path | None = None) -> dict[str, Path]:
    """Object -> teacher checkpoint for every object in ``objects``; raises naming those without one."""
    table = {}
    path = CFG_DIR / "experts.yaml" if registry is None else registry
    if path.exists():
        data = read_yaml(path) or {}
        unknown = sorted(set(data) - {"experts"})
        if unknown:
            raise ConfigError(f"{path}: unknown key {unknown[0]!r}; valid keys: experts")
        table = {str(k): Path(v) for k, v in (data.get("experts") or {}).items()}
    runs = output_dir("teacher") if runs is None else runs
    found, missing = {}, []
    for obj in objects:
        ckpt = table.get(obj)
        if ckpt is not None:
            ckpt = ckpt if ckpt.is_absolute() else REPO_ROOT / ckpt
            if not ckpt.exists():
                raise ConfigError(f"{path}: the teacher of {obj}, {ckpt}, does not exist")
        else:
            ckpt = newest_checkpoint(runs / obj) or shipped_teacher(obj)
        if ckpt is None:
            missing.append(obj)
        else:
            found[obj] = ckpt
    if missing:
        raise ConfigError(f"no teacher for {', '.join(missing)}: train it (make teacher OBJ=<name>) or map it to a "
                          f"checkpoint in {path} (teachers are looked up in {runs}/<object>/model_<iter>.pt, then in models/)")
    return found


def load_teacher_actor(ckpt_path: Path, obs: TensorDict, num_actions: int, device: str,
                       env_settings: dict) -> MLPModel:
    """The frozen deterministic actor of a teacher checkpoint, checked against the student env's settings."""
    ckpt = load_checkpoint(ckpt_path, map_location=device)
    saved = (ckpt.get("infos") or {}).get("env") or {}
    for key in SHARED_ENV_KEYS:
        if key in saved and saved[key] != env_settings[key]:
            raise ConfigError(f"teacher {ckpt_path}: {key} = {saved[key]!r}, but the student env has "
                              f"{env_settings[key]!r}")
    actor_cfg = dict(load_train_cfg(1)["actor"])
    actor_cfg.pop("class_name", None)
    actor = MLPModel(obs, {"actor": ["policy"]}, "actor", num_actions, **actor_cfg).to(device)
    try:
        actor.load_state_dict(ckpt["actor_state_dict"])
    except (KeyError, RuntimeError) as exc:
        raise ConfigError(f"teacher {ckpt_path} does not fit the student env's policy observation or actions: "
                          f"{str(exc).splitlines()[0]}") from exc
    actor.eval()
    for p in actor.parameters():
        p.requires_grad_(False)
    return actor


class ExpertSet:
    """One frozen teacher per object; ``actions(obs, object_index)`` asks each env's own teacher for the action the
    env would execute: its deterministic mean clipped to [-1, 1], as the env clips every action (a label beyond
    the bounds would only weigh down the regression)."""

    def __init__(self, checkpoints: dict[str, Path], objects: list[str], obs: TensorDict, num_actions: int,
                 device: str, env_settings: dict):
        self.objects = list(objects)
        self.paths = {o: checkpoints[o] for o in self.objects}
        self.actors = [load_teacher_actor(checkpoints[o], obs, num_actions, device, env_settings)
                       for o in self.objects]

    @torch.no_grad()
    def actions(self, obs: TensorDict, object_index: torch.Tensor) -> torch.Tensor:
        out = None
        for i, actor in enumerate(self.actors):
            ids = (object_index == i).nonzero().flatten()
            if len(ids) == 0:
                continue
            a = actor(obs[ids])
            if out is None:
                out = torch.zeros(obs.batch_size[0], a.shape[-1], device=a.device)
            out[ids] = a
        return out.clamp(-1.0, 1.0)
