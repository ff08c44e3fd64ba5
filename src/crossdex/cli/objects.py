"""Convex-decompose objects (CoACD) and sample their surface point clouds into the build cache, one object per
worker process: the asset pack's YCB objects and those of the drop-in folder (docs/objects.md).

    crossdex objects [--objects all|ycb5|a,b] [--jobs 2] [--force] [--method coacd|hull]

Prints what it derived from each drop-in mesh, then per-object time and piece count; writes
runs/results/objects_build-<n>objects-<date>.json. Cached objects (same parameters and mesh) are skipped, so an
interrupted build resumes.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from crossdex.errors import CrossDexError
from crossdex.objects.build_all import build_objects, plan_build


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--objects", default=None, help="all | ycb5 | comma-separated names (default: cfg)")
    p.add_argument("--jobs", type=int, default=2, help="worker processes (one object each)")
    p.add_argument("--force", action="store_true", help="ignore the cache")
    p.add_argument("--method", choices=["coacd", "hull"], default=None, help="override decompose.method")
    p.add_argument("--cfg", type=Path, default=None, help="objects config (default cfg/objects.yaml)")
    p.add_argument("--out", type=Path, default=None, help="summary folder (runs/results)")


def run(args: argparse.Namespace) -> int:
    try:
        plan = plan_build(args.objects, args.method, args.cfg)
    except CrossDexError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    return build_objects(plan, args.jobs, args.force, args.out)
