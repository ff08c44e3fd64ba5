"""``make tables``: the paper-shaped result tables from result JSONs.

    python tools/make_tables.py             # published (docs/results) + local (runs/results) -> runs/results.md
    python tools/make_tables.py --publish   # published only -> docs/results.md (make tables PUBLISH=1)
    python tools/make_tables.py --results DIR [--results DIR ...] --out FILE
"""

from __future__ import annotations

import argparse
from pathlib import Path

from crossdex.paths import PUBLISHED_RESULTS_DIR, REPO_ROOT, output_dir
from crossdex.reports.page import write_tables
from crossdex.reports.tables import NOT_RUN

PUBLISHED_TABLES = REPO_ROOT / "docs" / "results.md"


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--results", type=Path, action="append", default=None,
                   help="folder of result JSONs, repeatable (default: docs/results and runs/results)")
    p.add_argument("--out", type=Path, default=None, help="default: runs/results.md (with --publish docs/results.md)")
    p.add_argument("--publish", action="store_true",
                   help="the published tables: docs/results only, into docs/results.md")
    args = p.parse_args(argv)
    if args.publish and args.results:
        p.error("--publish tabulates docs/results alone: drop --results, or drop --publish and name --out")
    if args.publish:
        folders, out = [PUBLISHED_RESULTS_DIR], args.out or PUBLISHED_TABLES
    else:
        local = output_dir("results")
        folders = args.results or [PUBLISHED_RESULTS_DIR, *([local] if local.is_dir() else [])]
        out = args.out or output_dir("results.md")
    for folder in folders:
        if not folder.is_dir():
            raise SystemExit(f"error: results folder {folder} not found")
    out, tables = write_tables(folders, out)
    for name, table in tables.items():
        print(f"{name}: {len(table.rows)} rows, {sum(NOT_RUN in row for row in table.rows)} with cells not run")
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
