"""Result files: one JSON per measured run (fields in docs/results-format.md), written to the local output folder
(``runs/results/``, :func:`crossdex.paths.output_dir`); ``make publish`` copies chosen ones into docs/results/."""

from __future__ import annotations

import datetime as dt
import json
import os
import shlex
import subprocess
import sys
from pathlib import Path
from typing import Any

from crossdex.errors import CrossDexError
from crossdex.paths import REPO_ROOT, output_dir

# What every result file holds (docs/results-format.md).
RESULT_FIELDS = ("kind", "command", "commit", "device", "date", "wall_s", "metrics", "config")


def git_commit() -> str:
    """``git rev-parse HEAD`` plus ``-dirty`` when tracked files changed.

    ``CROSSDEX_COMMIT``, when set, names it instead (a copied tree on another machine, which may sit in an unrelated
    checkout); outside a checkout without it: ``none``.
    """
    if os.environ.get("CROSSDEX_COMMIT"):
        return os.environ["CROSSDEX_COMMIT"]
    try:
        head = subprocess.run(["git", "rev-parse", "HEAD"], cwd=REPO_ROOT, capture_output=True, text=True,
                              check=True).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=REPO_ROOT,
                               capture_output=True, text=True, check=True).stdout.strip()
        return head + ("-dirty" if dirty else "")
    except (OSError, subprocess.CalledProcessError):
        return "none"


# The code this process runs: read once, when it starts (its first import of this module), so a run that outlives a
# commit or an edit of the tree still names the code it ran.
COMMIT_AT_START = git_commit()


def device_name(device: str) -> str:
    """The device as torch reports it (``NVIDIA H100 80GB HBM3``) or ``cpu``."""
    if str(device).startswith("cuda"):
        import torch

        return torch.cuda.get_device_name(torch.device(device))
    return "cpu"


def write_result(kind: str, what: str, metrics: dict[str, Any], config: dict[str, Any], *, device: str,
                 wall_s: float, out_dir: Path | None = None, command: str | None = None) -> Path:
    """Write ``<kind>-<what>-<date>.json`` (``...-<date>-2.json`` and on if another process wrote that name in the
    same second: a result is never overwritten) and return its path."""
    now = dt.datetime.now(dt.timezone.utc)
    record = {
        "kind": kind,
        "command": command or shlex.join([Path(sys.argv[0]).name, *sys.argv[1:]]),
        "commit": COMMIT_AT_START,
        "device": device_name(device),
        "date": now.isoformat(timespec="seconds"),
        "wall_s": round(wall_s, 3),
        "metrics": metrics,
        "config": config,
    }
    out_dir = output_dir("results") if out_dir is None else Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    return _write_new(out_dir, f"{kind}-{what}-{now.strftime('%Y%m%dT%H%M%S')}",
                      json.dumps(record, indent=2, default=str) + "\n")


def _write_new(out_dir: Path, stem: str, text: str) -> Path:
    """Write ``text`` to a temporary file, then link it to the first free name ``stem.json``, ``stem-2.json``, ...:
    complete when it appears, and never in place of another result."""
    tmp = out_dir / f".{stem}.{os.getpid()}.tmp"
    tmp.write_text(text)
    try:
        for n in range(1, 1000):
            path = out_dir / (f"{stem}.json" if n == 1 else f"{stem}-{n}.json")
            try:
                os.link(tmp, path)
                return path
            except FileExistsError:
                continue
        raise FileExistsError(f"{out_dir}: 999 results named {stem}*.json")
    finally:
        tmp.unlink()


def read_result(path: Path) -> dict[str, Any]:
    """A result file's record; a :class:`CrossDexError` naming the file and what is wrong when it is not valid JSON
    or lacks one of :data:`RESULT_FIELDS`."""
    try:
        record = json.loads(Path(path).read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise CrossDexError(f"{path}: not a readable result JSON ({str(exc).splitlines()[0][:80]})") from None
    missing = [f for f in RESULT_FIELDS if not isinstance(record, dict) or f not in record]
    if missing:
        raise CrossDexError(f"{path}: not a result file, it lacks {', '.join(missing)} (every result has "
                            f"{', '.join(RESULT_FIELDS)})")
    if not isinstance(record["metrics"], dict) or not isinstance(record["config"], dict):
        raise CrossDexError(f"{path}: metrics and config must be objects")
    return record
