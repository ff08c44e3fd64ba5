"""Compact trained policies for ``models/``: a teacher's actor (weights in fp16, observation normaliser and action
std in fp32), its iteration, run id and env settings, without critic or optimizer, a few MB instead of 45.

Such a file is a checkpoint to every reader (``load_checkpoint``): ``make eval CKPT=models/...`` scores it, and
distillation reads its actor as a teacher. ``models/manifest.json`` names each file with its sha256, the result
JSON that scored it, its recipe, commit and samples (:func:`add_to_manifest`); :func:`export_model`
(``crossdex export-model``) exports a checkpoint and registers it.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import torch

from crossdex.errors import ConfigError
from crossdex.paths import repo_relative
from crossdex.rl.checkpoint import atomic_save, checkpoint_run_id, load_checkpoint
from crossdex.shipped import MODELS_DIR, file_sha256, update_manifest

FORMAT = "crossdex-actor-fp16"
FP32_PARTS = ("obs_normalizer", "std", "log_std")  # kept at full precision: statistics and the action noise


def _half(name: str, tensor: torch.Tensor) -> torch.Tensor:
    keep = not tensor.is_floating_point() or any(part in name for part in FP32_PARTS)
    return tensor.detach().cpu() if keep else tensor.detach().cpu().half()


def compact_actor(ckpt_path: str | os.PathLike, out: str | os.PathLike) -> Path:
    """Write the actor of teacher checkpoint ``ckpt_path`` to ``out`` (atomically), linear layers in fp16."""
    ckpt = load_checkpoint(ckpt_path)
    if "actor_state_dict" not in ckpt:
        raise ConfigError(f"{ckpt_path} holds no teacher actor (actor_state_dict); students are not exported yet")
    actor = {name: _half(name, t) for name, t in ckpt["actor_state_dict"].items()}
    return atomic_save({"iter": ckpt["iter"], "actor_state_dict": actor, "infos": ckpt.get("infos") or {},
                        "run_id": checkpoint_run_id(ckpt), "format": FORMAT}, out)


def add_to_manifest(model: Path, result: Path | None, models_dir: Path = MODELS_DIR) -> dict[str, Any]:
    """Enter ``model`` (a file in ``models_dir``) into ``models_dir/manifest.json``, replacing an entry of the same
    file: its size, sha256, run id, iteration, samples, recipe and commit (from the checkpoint's infos) and the
    result JSON that scored it (its path relative to the repository, and the success it reports)."""
    ckpt = load_checkpoint(model)
    infos = ckpt.get("infos") or {}
    entry: dict[str, Any] = {"file": model.name, "bytes": model.stat().st_size, "sha256": file_sha256(model),
                             "format": ckpt.get("format"), "run_id": checkpoint_run_id(ckpt),
                             "iteration": int(ckpt["iter"]), "samples": infos.get("samples"),
                             "objects": (infos.get("env") or {}).get("objects"),
                             "hands": (infos.get("env") or {}).get("hands"),
                             "recipe": (infos.get("overrides") or {}).get("recipe"),
                             "start": (infos.get("overrides") or {}).get("start")}
    if result is not None:
        record = json.loads(Path(result).read_text())
        entry |= {"result": repo_relative(result), "result_device": record.get("device"),
                  "commit": record.get("commit"), "success": record["metrics"].get("success"),
                  "by_start": record["metrics"].get("by_start")}
    update_manifest("models", [entry], models_dir)
    return entry


def export_model(ckpt: Path, name: str, result: Path | None = None, models_dir: Path = MODELS_DIR
                 ) -> dict[str, Any]:
    """Compact ``ckpt`` into ``models_dir/<name>.pt`` and enter it in the manifest with the ``result`` that scored
    it."""
    models_dir.mkdir(parents=True, exist_ok=True)
    out = compact_actor(ckpt, models_dir / f"{name}.pt")
    entry = add_to_manifest(out, result, models_dir)
    print(f"{out}: {entry['bytes'] / 2**20:.1f} MiB, iteration {entry['iteration']}")
    return entry
