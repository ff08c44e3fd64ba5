"""The paper-shaped result tables from result JSONs (``make tables``).

    crossdex tables             # published (docs/results) + local (runs/results) -> runs/results.md
    crossdex tables --publish   # published only -> docs/results.md (make tables PUBLISH=1)
    crossdex tables --results DIR [--results DIR ...] --out FILE
"""

from __future__ import annotations

import argparse
from pathlib import Path

from crossdex.cli.common import UsageError
from crossdex.errors import CrossDexError
from crossdex.paths import PUBLISHED_RESULTS_DIR, REPO_ROOT, output_dir
from crossdex.reports.page import write_tables
from crossdex.reports.tables import NOT_RUN

PUBLISHED_TABLES = REPO_ROOT / "docs" / "results.md"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--results", type=Path, action="append", default=None,
                   help="folder of result JSONs, repeatable (default: docs/results and runs/results)")
    p.add_argument("--out", type=Path, default=None, help="default: runs/results.md (with --publish docs/results.md)")
    p.add_argument("--publish", action="store_true",
                   help="the published tables: docs/results only, into docs/results.md")


def run(args: argparse.Namespace) -> int:
    if args.publish and args.results:
        raise UsageError("--publish tabulates docs/results alone: drop --results, or drop --publish and name --out")
    if args.publish:
        folders, out = [PUBLISHED_RESULTS_DIR], args.out or PUBLISHED_TABLES
    else:
        local = output_dir("results")
        folders = args.results or [PUBLISHED_RESULTS_DIR, *([local] if local.is_dir() else [])]
        out = args.out or output_dir("results.md")
    for folder in folders:
        if not folder.is_dir():
            raise CrossDexError(f"results folder {folder} not found")
    out, tables = write_tables(folders, out)
    for name, table in tables.items():
        print(f"{name}: {len(table.rows)} rows, {sum(NOT_RUN in row for row in table.rows)} with cells not run")
    print(f"wrote {out}")
    return 0
