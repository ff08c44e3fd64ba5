"""Copy chosen local outputs into the published docs (``crossdex publish``, the one way they change).

A result JSON (checked: every field of docs/results-format.md) goes to docs/results/ under its own name and never
replaces a different published file; an image goes to docs/img/, under its path below runs/img/ (so
runs/img/hands/leap.png replaces docs/img/hands/leap.png). Every file is checked before any is copied.
"""

from __future__ import annotations

import filecmp
import shutil
from collections.abc import Sequence
from pathlib import Path

from crossdex import paths
from crossdex.errors import CrossDexError
from crossdex.paths import output_dir, repo_relative
from crossdex.results import read_result

IMAGE_SUFFIXES = (".png", ".jpg", ".gif", ".mp4", ".webm")


def destination(path: Path) -> Path:
    """Where ``path`` is published (under ``crossdex.paths.PUBLISHED_RESULTS_DIR`` or ``PUBLISHED_IMG_DIR``); a
    :class:`CrossDexError` when it is not a result file or an image."""
    if path.suffix == ".json":
        record = read_result(path)
        if str(record["commit"]).endswith("-dirty"):
            print(f"warning: {path} was measured with uncommitted changes (commit {record['commit']})")
        return paths.PUBLISHED_RESULTS_DIR / path.name
    if path.suffix.lower() in IMAGE_SUFFIXES:
        local = output_dir("img")
        inside = path.resolve().is_relative_to(local.resolve())
        return paths.PUBLISHED_IMG_DIR / (path.resolve().relative_to(local.resolve()) if inside else path.name)
    raise CrossDexError(f"{path}: cannot publish a {path.suffix or 'suffix-less'} file; valid: result .json, "
                        f"images {' '.join(IMAGE_SUFFIXES)}")


def publish(files: Sequence[Path]) -> list[Path]:
    """Check every file, then copy each to its :func:`destination` (atomically); returns the destinations."""
    plan: list[tuple[Path, Path]] = []
    for path in files:
        if not path.is_file():
            raise CrossDexError(f"{path}: no such file")
        dest = destination(path)
        if dest.suffix == ".json" and dest.exists() and not filecmp.cmp(path, dest, shallow=False):
            raise CrossDexError(f"{path}: docs/results/{dest.name} exists with other content (results are never "
                                "replaced: a new run writes a new name)")
        plan.append((path, dest))
    for path, dest in plan:
        if dest.exists() and filecmp.cmp(path, dest, shallow=False):
            print(f"{repo_relative(dest)}: already published")
            continue
        dest.parent.mkdir(parents=True, exist_ok=True)
        tmp = dest.with_name(f".{dest.name}.tmp")
        shutil.copyfile(path, tmp)
        tmp.replace(dest)
        print(f"published {repo_relative(path)} -> {repo_relative(dest)}")
    return [dest for _, dest in plan]
