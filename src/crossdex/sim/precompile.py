"""Compile the kernels of several MuJoCo Warp models at once, before their first step.

Warp compiles a module the first time one of its kernels is launched, one module after the other: on a fresh H200
machine the mug scene of the four training hands compiled 81 modules in 294 s. :func:`compile_kernels` first runs
each model's step as a *record pass* in which ``Module.load`` notes (module, device, block_dim) and returns nothing
(which makes ``wp.launch`` return without launching), then loads every noted module from a thread pool, as
``wp.force_load`` does with ``max_workers``. Compilation runs in native code without the GIL, so the modules compile
in parallel (docs/scene.md has what that gained). A module the record pass missed is still compiled by the real
step, as before.
"""

from __future__ import annotations

import os
import random
import time
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import ThreadPoolExecutor
from contextlib import contextmanager
from dataclasses import dataclass

import warp as wp
from warp._src.context import Module

from crossdex.sim.warp_sim import WarpSim

#: (module, device alias, block_dim) as the step's launches ask ``Module.load`` for them
LoadRequest = tuple[Module, str, int | None]
PLACEHOLDER_BLOCK = 256  # what the record pass's occupancy queries answer (the launches' grid sizes only)


@dataclass(frozen=True)
class CompileReport:
    modules: int  # module variants the record pass found
    workers: int
    seconds: float  # wall time of the record pass and the parallel loads


@contextmanager
def recording_loads(requests: set[LoadRequest]) -> Iterator[None]:
    """Inside, kernel launches only add their module to ``requests``; nothing runs on the device.

    ``wp.capture_while`` and ``wp.capture_if`` run their bodies once each instead of testing a condition that no
    kernel updates. ``wp.get_suggested_block_size`` (an occupancy query on a loaded kernel, which MuJoCo Warp uses
    for the grid size of its broadphase, convex-collision and solver launches, never for their block size) notes the
    module variant it would load and answers a placeholder. Arrays may still be zeroed or copied by non-kernel calls:
    restore the data afterwards.
    """
    originals = Module.load, wp.capture_while, wp.capture_if, wp.get_suggested_block_size

    def load(module: Module, device, block_dim: int | None = None, *args, **kwargs) -> None:
        requests.add((module, wp.get_device(device).alias, block_dim))
        return None

    def capture_while(condition, while_body: Callable, stream=None, **kwargs) -> None:
        while_body(**kwargs)

    def capture_if(condition, on_true: Callable | None = None, on_false: Callable | None = None, stream=None,
                   **kwargs) -> None:
        for branch in (on_true, on_false):
            if callable(branch):
                branch(**kwargs)

    def suggested_block_size(kernel, device=None) -> tuple[int, int]:
        dev = wp.get_device(device)
        if dev.is_cpu:
            return (1, 1)
        requests.add((kernel.module, dev.alias, kernel.module.options["block_dim"]))
        return (PLACEHOLDER_BLOCK, dev.sm_count)

    Module.load, wp.capture_while, wp.capture_if, wp.get_suggested_block_size = (load, capture_while, capture_if,
                                                                                  suggested_block_size)
    try:
        yield
    finally:
        Module.load, wp.capture_while, wp.capture_if, wp.get_suggested_block_size = originals


def load_order(requests: set[LoadRequest], seed: int) -> list[LoadRequest]:
    """The requests in an order shuffled by ``seed`` (the process id): processes that start together on one kernel
    cache (teachers of several objects sharing a GPU) then compile different modules first and find each other's
    in the cache, instead of all compiling the same module at the same time."""
    jobs = sorted(requests, key=lambda r: (r[0].name, r[1], r[2] or 0))
    random.Random(seed).shuffle(jobs)
    return jobs


def load_in_parallel(requests: set[LoadRequest], workers: int) -> None:
    """Load (compiling where the kernel cache lacks them) the requested module variants from ``workers`` threads."""
    jobs = load_order(requests, os.getpid())
    if workers <= 1:
        for module, device, block_dim in jobs:
            module.load(device, block_dim)
        return
    with ThreadPoolExecutor(max_workers=workers) as pool:
        for future in [pool.submit(module.load, device, block_dim) for module, device, block_dim in jobs]:
            future.result()


def compile_kernels(passes: Sequence[Callable[[], None]], workers: int = -1) -> CompileReport:
    """Record the module loads of ``passes`` (each a callable that launches one model's kernels under its own device
    and stream, e.g. :meth:`crossdex.sim.WarpSim.kernel_pass`), then load them all from ``workers`` threads (-1: one
    per core)."""
    start = time.perf_counter()
    workers = len(os.sched_getaffinity(0)) if workers < 0 else workers  # the cores this process may use
    requests: set[LoadRequest] = set()
    with recording_loads(requests):
        for run in passes:
            run()
    load_in_parallel(requests, workers)
    return CompileReport(modules=len(requests), workers=workers, seconds=time.perf_counter() - start)


def setup_together(sims: Sequence[WarpSim], workers: int = -1) -> CompileReport | None:
    """Compile the kernels of ``sims`` (made with ``defer_setup=True``) together, then set each up
    (:meth:`crossdex.sim.WarpSim.setup`); ``workers=0`` skips the compile pass (each module builds when first
    launched)."""
    report = None
    if workers != 0:
        try:
            report = compile_kernels([s.kernel_pass for s in sims], workers)
        except Exception as exc:  # an optimisation only: the step below compiles whatever is missing, one by one
            print(f"[precompile] compiling together failed ({type(exc).__name__}: {exc}); the first step compiles "
                  f"the kernels one module at a time", flush=True)
    for sim in sims:
        sim.setup()
    return report
