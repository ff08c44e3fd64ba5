"""Train the teachers of several objects side by side on one device (``crossdex teachers``, ``make teachers``).

One ``crossdex teacher`` process per object, all started together with the same arguments, each with its own run
folder (``<runs-root>/<object>``) and log (``<run>/train.log``). On one GPU the processes fill each other's idle
time: four teachers of 8192 envs collected 1.8x as many samples per second together as one alone (H200,
docs/findings.md), and they share the compiled kernels through the Warp cache (each compiles its modules in its own
order, ``crossdex.sim.precompile``).
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

from crossdex.errors import ConfigError
from crossdex.objects.catalog import resolve_scene_objects

OWN_FLAGS = ("--object", "--run-dir")  # set per object here


def teacher_objects(spec: str) -> list[str]:
    """``"025_mug,ycb5"`` -> the objects, each once (a :class:`ConfigError` if one is named twice)."""
    objects = [o for part in spec.split(",") for o in resolve_scene_objects(part.strip())]
    if len(set(objects)) != len(objects):
        raise ConfigError(f"--objects {spec}: an object is named twice (one run folder each)")
    return objects


def own_flag(teacher_args: list[str]) -> str | None:
    """The first of :data:`OWN_FLAGS` that ``teacher_args`` set (each teacher gets its own), else None."""
    return next((flag for flag in OWN_FLAGS if any(a == flag or a.startswith(flag + "=") for a in teacher_args)),
                None)


def teacher_command(obj: str, run_dir: Path, teacher_args: list[str]) -> list[str]:
    return [sys.executable, "-m", "crossdex.cli", "teacher", "--object", obj, "--run-dir", str(run_dir),
            *teacher_args]


def result_line(log: Path) -> str:
    """The ``result: <path>`` line a finished teacher prints last, or the log's last line."""
    lines = [ln for ln in log.read_text(errors="replace").splitlines() if ln.strip()]
    found = [ln for ln in lines if ln.startswith("result: ")]
    return found[-1] if found else (lines[-1] if lines else "(empty log)")


def train_teachers(objects: list[str], runs_root: Path, teacher_args: list[str]) -> dict[str, int]:
    """Start one teacher per object with ``teacher_args``, wait for all of them; returns each one's exit status."""
    procs: dict[str, tuple[subprocess.Popen, Path]] = {}
    try:
        for obj in objects:
            run_dir = runs_root / obj
            run_dir.mkdir(parents=True, exist_ok=True)
            log = run_dir / "train.log"
            with open(log, "w") as out:  # the child keeps its own handle
                procs[obj] = (subprocess.Popen(teacher_command(obj, run_dir, teacher_args), stdout=out,
                                               stderr=subprocess.STDOUT), log)
            print(f"[{obj}] started, log {log}", flush=True)
        status = {obj: proc.wait() for obj, (proc, _) in procs.items()}
    except BaseException:  # Ctrl-C or a failed start: leave no teacher running on its own
        for proc, _ in procs.values():
            proc.terminate()
        raise
    for obj, (_, log) in procs.items():
        print(f"[{obj}] exit {status[obj]}: {result_line(log)}")
    return status
