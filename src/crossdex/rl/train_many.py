"""Train the teachers of several objects side by side on one device (``make teachers OBJS=ycb5``).

One ``crossdex.rl.train_teacher`` process per object, all started together with the same arguments, each with its
own run folder (``<runs-root>/<object>``, default ``runs/teacher/<object>``) and log (``<run>/train.log``). On one
GPU the processes fill each other's idle time: four teachers of 8192 envs collected 1.8x as many samples per
second together as one alone (H200, docs/findings.md), and they share the compiled kernels through the
Warp cache (each compiles its modules in its own order, ``crossdex.sim.precompile``). Every other argument goes to
each ``train_teacher`` as it is, e.g. ``--recipe grasp-curriculum --time-limit 15``; ``--stop-at`` gives them one
common end. Exit status 1 if any run failed.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
from pathlib import Path

from crossdex.errors import ConfigError, run_command
from crossdex.objects.catalog import resolve_scene_objects
from crossdex.paths import output_dir

OWN_FLAGS = ("--object", "--run-dir")  # set per object here


def parse_args(argv: list[str] | None = None) -> tuple[argparse.Namespace, list[str]]:
    # no abbreviations: --object (a train_teacher flag) must not pass for --objects
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter,
                                allow_abbrev=False)
    p.add_argument("--objects", required=True, help="comma-separated YCB names or a set such as ycb5 (or 'box')")
    p.add_argument("--runs-root", type=Path, default=output_dir("teacher"),
                   help="each object's run folder is <runs-root>/<object>")
    args, teacher_args = p.parse_known_args(argv)
    for flag in OWN_FLAGS:
        if any(a == flag or a.startswith(flag + "=") for a in teacher_args):
            p.error(f"{flag}: set per object by train_many (use --objects and --runs-root)")
    objects = [o for spec in args.objects.split(",") for o in resolve_scene_objects(spec.strip())]
    if len(set(objects)) != len(objects):
        raise ConfigError(f"--objects {args.objects}: an object is named twice (one run folder each)")
    args.objects = objects
    return args, teacher_args


def teacher_command(obj: str, run_dir: Path, teacher_args: list[str]) -> list[str]:
    return [sys.executable, "-m", "crossdex.rl.train_teacher", "--object", obj, "--run-dir", str(run_dir),
            *teacher_args]


def result_line(log: Path) -> str:
    """The ``result: <path>`` line a finished ``train_teacher`` prints last, or the log's last line."""
    lines = [ln for ln in log.read_text(errors="replace").splitlines() if ln.strip()]
    found = [ln for ln in lines if ln.startswith("result: ")]
    return found[-1] if found else (lines[-1] if lines else "(empty log)")


def main(argv: list[str] | None = None) -> dict[str, int]:
    """Start one teacher per object, wait for all of them; returns each object's exit status."""
    args, teacher_args = parse_args(argv)
    procs: dict[str, tuple[subprocess.Popen, Path]] = {}
    try:
        for obj in args.objects:
            run_dir = args.runs_root / obj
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


def cli() -> None:
    status = main()
    if any(status.values()):
        raise SystemExit(1)


if __name__ == "__main__":
    run_command(cli)
