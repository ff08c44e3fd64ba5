"""Checkpoints: atomic writes, safe loads (``weights_only=True``), and splitting into parts (for moving large files between machines)."""

from __future__ import annotations

import os
import re
import secrets
import time
from pathlib import Path
from typing import Any

import torch

from crossdex.errors import CrossDexError

POLICY_KEYS = ("actor_state_dict", "student_state_dict")  # a teacher (rsl-rl PPO) or a distilled student
OPTIMIZER_KEYS = ("optimizer_state_dict",)  # what a resume needs beyond the weights (slim_checkpoint drops it)


class CheckpointError(CrossDexError):
    """A checkpoint is missing, corrupt or of the wrong kind."""


def new_run_id() -> str:
    """A name for one training run that its checkpoints keep across resumes and moves between machines
    (``infos.run_id``), so that results of one run are pooled as one (:mod:`crossdex.reports.tables`): UTC start time and
    six random hex digits."""
    return f"{time.strftime('%Y%m%dT%H%M%SZ', time.gmtime())}-{secrets.token_hex(3)}"


def checkpoint_run_id(ckpt: dict) -> str | None:
    """The ``run_id`` a loaded checkpoint carries (None for checkpoints written before run ids)."""
    run_id = (ckpt.get("infos") or {}).get("run_id")
    return run_id if isinstance(run_id, str) and run_id else None


def atomic_save(obj: Any, path: str | os.PathLike) -> Path:
    """``torch.save`` to a temporary file in the same folder, then rename: a crash never leaves half a file."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp{os.getpid()}")
    torch.save(obj, tmp)
    with open(tmp, "rb") as f:
        os.fsync(f.fileno())
    os.replace(tmp, path)
    return path


def _load_failure(exc: Exception) -> str:
    """The telling part of a failed ``torch.load``: the unpickler's own complaint where torch wraps it in advice
    (which would suggest ``weights_only=False``, never taken here), else the first sentence of the first line."""
    text = str(exc)
    if "WeightsUnpickler error:" in text:
        text = text.split("WeightsUnpickler error:", 1)[1].strip().split("\n\n")[0]
    first = " ".join((text.splitlines() or [""])[0].split())
    first = re.split(r"(?<=\.) ", first, maxsplit=1)[0]  # torch's zip reader goes on with advice after its complaint
    return f"{type(exc).__name__}: {first[:200]}"


def load_checkpoint(path: str | os.PathLike, map_location: str | torch.device | None = "cpu",
                    mmap: bool = False) -> dict[str, Any]:
    """Load a training checkpoint without unpickling arbitrary objects; bad files raise :class:`CheckpointError`.

    Tensors land on ``map_location`` (default the CPU), so a checkpoint written on a GPU loads anywhere.
    ``mmap=True`` maps the tensor data instead of reading it (cheap when only ``infos`` is wanted)."""
    path = Path(path)
    if not path.is_file():
        raise CheckpointError(f"checkpoint {path} not found")
    try:
        data = torch.load(path, map_location=map_location or "cpu", weights_only=True, mmap=mmap)
    except Exception as exc:  # torch raises several types for truncated or foreign files
        raise CheckpointError(f"checkpoint {path} is corrupt or not a torch checkpoint: {_load_failure(exc)}") \
            from exc
    if not isinstance(data, dict) or "iter" not in data or not any(k in data for k in POLICY_KEYS):
        keys = sorted(data) if isinstance(data, dict) else type(data).__name__
        raise CheckpointError(f"checkpoint {path} lacks iter and one of {', '.join(POLICY_KEYS)} (has {keys})")
    return data


def slim_checkpoint(path: str | os.PathLike, out: str | os.PathLike) -> Path:
    """Write ``path`` without its optimizer state to ``out`` (atomically): the weights, iteration and infos that
    evaluation, distillation and finetuning read, in a third of the size (15 MB for a teacher instead of 45), so a
    few of them move between machines quickly. It cannot resume training (the optimizer state is gone)."""
    ckpt = load_checkpoint(path)
    return atomic_save({k: v for k, v in ckpt.items() if k not in OPTIMIZER_KEYS}, out)


def split_file(path: str | os.PathLike, out_dir: str | os.PathLike, part_bytes: int = 15 * 2**20) -> list[Path]:
    """Cut ``path`` into ``<name>.partNN`` files of at most ``part_bytes`` (for channels with a per-file size limit)."""
    path, out_dir = Path(path), Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    parts = []
    with open(path, "rb") as f:
        for i, chunk in enumerate(iter(lambda: f.read(part_bytes), b"")):
            part = out_dir / f"{path.name}.part{i:02d}"
            part.write_bytes(chunk)
            parts.append(part)
    return parts


def join_parts(first_part: str | os.PathLike, out: str | os.PathLike) -> Path:
    """Concatenate ``<name>.part00``, ``part01``, ... back into ``out`` (written atomically)."""
    first = Path(first_part)
    stem = first.name.rsplit(".part", 1)[0]
    parts = sorted(first.parent.glob(f"{stem}.part[0-9][0-9]"))
    if not parts:
        raise CheckpointError(f"no parts {stem}.partNN next to {first}")
    out = Path(out)
    tmp = out.with_name(f".{out.name}.tmp")
    with open(tmp, "wb") as f:
        for p in parts:
            f.write(p.read_bytes())
    os.replace(tmp, out)
    return out


def checkpoints_by_iteration(folder: str | os.PathLike, prefix: str = "model") -> list[Path]:
    """The ``<prefix>_<iter>.pt`` files in ``folder``, oldest iteration first (empty if there is none)."""
    folder = Path(folder)
    if not folder.is_dir():
        return []
    found = [(int(m.group(1)), p) for p in folder.glob(f"{prefix}_*.pt")
             if (m := re.fullmatch(rf"{re.escape(prefix)}_(\d+)\.pt", p.name))]
    return [p for _, p in sorted(found)]


def newest_checkpoint(folder: str | os.PathLike, prefix: str = "model") -> Path | None:
    """The ``<prefix>_<iter>.pt`` with the highest iteration in ``folder`` (None if there is none)."""
    found = checkpoints_by_iteration(folder, prefix)
    return found[-1] if found else None


def prune_checkpoints(folder: str | os.PathLike, keep: int, prefix: str = "model") -> list[Path]:
    """Delete all but the ``keep`` newest ``<prefix>_<iter>.pt`` in ``folder``; returns the deleted paths."""
    if keep < 1:
        raise ValueError(f"keep={keep}: keep at least the newest checkpoint")
    old = checkpoints_by_iteration(folder, prefix)[:-keep]
    for path in old:
        path.unlink(missing_ok=True)
    return old
