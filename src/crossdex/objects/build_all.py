"""Build many objects at once: convex pieces (CoACD) and surface point clouds into the build cache, one object per
worker process, longest first, with a summary result JSON (``crossdex objects``)."""

from __future__ import annotations

import dataclasses
import multiprocessing
import os
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path

from crossdex.objects.build import build_object
from crossdex.objects.catalog import (DecomposeCfg, MassCfg, PointsCfg, load_mesh, load_objects_cfg, object_info,
                                      resolve_objects)
from crossdex.objects.decompose import mass_properties
from crossdex.results import write_result


@dataclass(frozen=True)
class BuildPlan:
    """The objects to build (longest first), with what settings, and a line per drop-in object."""

    names: list[str]
    decompose: DecomposeCfg
    points: PointsCfg
    described: list[str]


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


def plan_build(objects: str | None = None, method: str | None = None, cfg_path: Path | None = None) -> BuildPlan:
    """What :func:`build_objects` will build: ``objects`` (all | ycb5 | comma-separated; default the config's) with
    the objects config ``cfg_path`` (default cfg/objects.yaml), ``method`` overriding its decompose method."""
    cfg = load_objects_cfg(cfg_path)
    dcfg = cfg.decompose if method is None else dataclasses.replace(cfg.decompose, method=method)
    names = resolve_objects(objects or cfg.objects)
    names.sort(key=_cost, reverse=True)
    return BuildPlan(names, dcfg, cfg.points, [_describe(n, cfg.mass) for n in names if object_info(n).dropin])


def build_objects(plan: BuildPlan, jobs: int = 2, force: bool = False, out: Path | None = None) -> int:
    """Build ``plan``'s objects with ``jobs`` processes (cached ones are skipped unless ``force``), print each, write
    an ``objects_build`` result to ``out`` (default runs/results) unless all were cached; 1 if any failed, else 0."""
    names, dcfg = plan.names, plan.decompose
    jobs = max(1, min(jobs, len(names)))
    # One OpenMP thread per worker (set before the workers import coacd); quiet CoACD.
    os.environ["OMP_NUM_THREADS"] = str(max(1, (os.cpu_count() or 1) // jobs))
    if plan.described:
        print("\n".join(plan.described), flush=True)
    print(f"decomposing {len(names)} objects with {jobs} processes, method {dcfg.method}", flush=True)

    t0 = time.perf_counter()
    pieces: dict[str, int] = {}
    seconds: dict[str, float] = {}
    cached: list[str] = []
    failed: dict[str, str] = {}
    # Spawned, not forked, workers: a fork of a process in which CoACD's OpenMP threads have run can hang in CoACD.
    with ProcessPoolExecutor(max_workers=jobs, mp_context=multiprocessing.get_context("spawn")) as pool:
        futures = {pool.submit(build_object, n, dcfg, plan.points, force): n for n in names}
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
        path = write_result("objects_build", f"{len(pieces)}objects", metrics, {"params": dataclasses.asdict(dcfg)},
                            device="cpu", wall_s=wall, out_dir=out)
        print(f"summary -> {path}")
    return 1 if failed else 0
