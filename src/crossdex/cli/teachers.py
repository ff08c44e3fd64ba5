"""Train the teachers of several objects side by side on one device (``make teachers OBJS=ycb5``).

One ``crossdex teacher`` process per object, all started together with the same arguments, each with its own run
folder (``<runs-root>/<object>``, default ``runs/teacher/<object>``) and log (``<run>/train.log``). On one GPU the
processes fill each other's idle time, and they share the compiled kernels through the Warp cache. Every other
argument goes to each teacher as it is, e.g. ``--recipe grasp-curriculum --time-limit 15``; ``--stop-at`` gives
them one common end. Exit status 1 if any run failed.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from crossdex.cli.common import UsageError
from crossdex.paths import output_dir
from crossdex.rl.teachers import own_flag, teacher_objects, train_teachers

PASS_THROUGH = True  # the options this parser does not know go to every teacher (args.passed_on)


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--objects", required=True, help="comma-separated YCB names or a set such as ycb5 (or 'box')")
    p.add_argument("--runs-root", type=Path, default=output_dir("teacher"),
                   help="each object's run folder is <runs-root>/<object>")


def parse(args: argparse.Namespace, teacher_args: list[str]) -> list[str]:
    """The objects, checked with the teachers' arguments (which must leave each teacher's own flags alone)."""
    flag = own_flag(teacher_args)
    if flag is not None:
        raise UsageError(f"{flag}: set per object by crossdex teachers (use --objects and --runs-root)")
    return teacher_objects(args.objects)


def run(args: argparse.Namespace) -> dict[str, int]:
    status = train_teachers(parse(args, args.passed_on), args.runs_root, args.passed_on)
    if any(status.values()):
        raise SystemExit(1)
    return status
