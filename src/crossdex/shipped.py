"""What the repository ships under ``models/`` (retarget networks, compact teachers): the folder, the sha256 of a
file, atomic writes, and ``models/manifest.json``, one list of entries per section (``"retarget"``, ``"models"``)."""

from __future__ import annotations

import hashlib
import json
import os
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

from crossdex.paths import REPO_ROOT

MODELS_DIR = REPO_ROOT / "models"


def file_sha256(path: str | os.PathLike) -> str:
    with open(path, "rb") as f:
        return hashlib.file_digest(f, "sha256").hexdigest()


def atomic_write(path: Path, write: Callable[[Path], object]) -> None:
    """``write(tmp_path)``, then the temporary file replaces ``path`` (a reader never sees half a file)."""
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    os.close(fd)
    try:
        write(Path(tmp))
        os.chmod(tmp, 0o644)  # mkstemp's file is private
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def shipped_teacher(obj: str, models_dir: Path = MODELS_DIR) -> Path | None:
    """The compact teacher of ``obj`` that ``models/manifest.json`` lists (the one of most samples), if any."""
    manifest = models_dir / "manifest.json"
    entries = json.loads(manifest.read_text()).get("models", []) if manifest.is_file() else []
    mine = [e for e in entries if e.get("objects") == [obj]]
    return models_dir / max(mine, key=lambda e: e.get("samples") or 0)["file"] if mine else None


def update_manifest(section: str, entries: list[dict[str, Any]], models_dir: Path) -> Path:
    """Enter ``entries`` under ``section`` of ``models_dir/manifest.json``, replacing those of the same ``file`` and
    keeping every other entry and section (sorted by file); read, modified and replaced atomically."""
    path = models_dir / "manifest.json"
    manifest = json.loads(path.read_text()) if path.exists() else {}
    files = {e["file"] for e in entries}
    kept = [e for e in manifest.get(section, []) if e["file"] not in files]
    manifest[section] = sorted(kept + entries, key=lambda e: e["file"])
    atomic_write(path, lambda tmp: tmp.write_text(json.dumps(manifest, indent=1) + "\n"))
    return path
