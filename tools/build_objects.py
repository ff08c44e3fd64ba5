#!/usr/bin/env python
"""Convex-decompose objects (CoACD) and sample their surface point clouds into the build cache, one object per
worker process: the asset pack's YCB objects and those of the drop-in folder (docs/objects.md).

    python tools/build_objects.py [--objects all|ycb5|a,b] [--jobs 2] [--force] [--method coacd|hull]

Prints what it derived from each drop-in mesh, then per-object time and piece count; writes
runs/results/objects_build-<n>objects-<date>.json. Cached objects (same parameters and mesh) are skipped, so an
interrupted build resumes.
"""

from __future__ import annotations

import argparse
import dataclasses
import multiprocessing
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path

from crossdex.errors import CrossDexError
from crossdex.objects.build import build_object
from crossdex.objects.catalog import MassCfg, load_mesh, load_objects_cfg, object_info, resolve_objects
from crossdex.objects.decompose import mass_properties
from crossdex.results import write_result


def _describe(name: str, mass: MassCfg) -> str:
    """One line of what a drop-in object's catalogue entry holds (all derived from its mesh)."""
    info = object_info(name)
    size = " x ".join(f"{e:.3f}" for e in info.extents)
    volume = "open mesh" if info.volume is None else f"{info.volume * 1e6:.1f} cm^3"
    com = ", ".join(f"{c:.3f}" for c in info.com)
    return (f"  {name:28s} drop-in {info.mesh_path.name}: {size} m, {volume}, centre of mass ({com}) m, "
            f"{info.faces} faces, {'watertight' if info.watertight else 'not watertight'}, "
            f"{mass_properties(name, mass).mass:.3g} kg")


def _cost(name: str) -> float:
    """Longest-first ordering: hull volume / volume (non-convex objects take CoACD longest)."""
    mesh = load_mesh(name)
    return mesh.convex_hull.volume / max(mesh.volume, 1e-12)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--objects", default=None, help="all | ycb5 | comma-separated names (default: cfg)")
    ap.add_argument("--jobs", type=int, default=2, help="worker processes (one object each)")
    ap.add_argument("--force", action="store_true", help="ignore the cache")
    ap.add_argument("--method", choices=["coacd", "hull"], default=None, help="override decompose.method")
    ap.add_argument("--cfg", type=Path, default=None, help="objects config (default cfg/objects.yaml)")
    ap.add_argument("--out", type=Path, default=None, help="summary folder (runs/results)")
    args = ap.parse_args(argv)
    try:
        cfg = load_objects_cfg(args.cfg)
        dcfg = cfg.decompose if args.method is None else dataclasses.replace(cfg.decompose, method=args.method)
        names = resolve_objects(args.objects or cfg.objects)
        names.sort(key=_cost, reverse=True)
        described = [_describe(n, cfg.mass) for n in names if object_info(n).dropin]
    except CrossDexError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    jobs = max(1, min(args.jobs, len(names)))
    # One OpenMP thread per worker (set before the workers import coacd); quiet CoACD.
    os.environ["OMP_NUM_THREADS"] = str(max(1, (os.cpu_count() or 1) // jobs))
    if described:
        print("\n".join(described), flush=True)
    print(f"decomposing {len(names)} objects with {jobs} processes, method {dcfg.method}", flush=True)

    t0 = time.perf_counter()
    pieces: dict[str, int] = {}
    seconds: dict[str, float] = {}
    cached: list[str] = []
    failed: dict[str, str] = {}
    # Spawned, not forked, workers: a fork of a process in which CoACD's OpenMP threads have run can hang in CoACD.
    with ProcessPoolExecutor(max_workers=jobs, mp_context=multiprocessing.get_context("spawn")) as pool:
        futures = {pool.submit(build_object, n, dcfg, cfg.points, args.force): n for n in names}
        for fut in as_completed(futures):
            name = futures[fut]
            try:
                _, count, sec, was_cached = fut.result()
            except Exception as exc:  # report and continue with the others
                failed[name] = f"{type(exc).__name__}: {exc}"
                print(f"  {name:28s} FAILED {failed[name]}", flush=True)
                continue
            pieces[name], seconds[name] = count, round(sec, 2)
            if was_cached:
                cached.append(name)
            tag = " (cached)" if was_cached else ""
            print(f"  {name:28s} {count:2d} pieces {sec:7.1f} s{tag}   [{len(pieces)}/{len(names)}]", flush=True)
    wall = time.perf_counter() - t0

    counts = sorted(pieces.values())
    metrics = {
        "objects": len(pieces),
        "total_pieces": sum(counts),
        "pieces_min_median_max": [counts[0], counts[len(counts) // 2], counts[-1]] if counts else [],
        "pieces_per_object": dict(sorted(pieces.items())),
        "seconds_per_object": dict(sorted(seconds.items())),
        "cached_objects": sorted(cached),
        "failed": failed,
        "jobs": jobs,
        "cpu_count": os.cpu_count(),
    }
    print(f"{len(pieces)} objects, {sum(counts)} pieces, wall {wall:.1f} s")
    if pieces and len(cached) == len(pieces):  # keep the measured summary of the run that built them
        print("everything was cached: summary not written (use --force to rebuild and time)")
    elif pieces:
        out = write_result("objects_build", f"{len(pieces)}objects", metrics, {"params": dataclasses.asdict(dcfg)},
                           device="cpu", wall_s=wall, out_dir=args.out)
        print(f"summary -> {out}")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
