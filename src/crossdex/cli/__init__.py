"""The ``crossdex`` command: one subcommand per task (``crossdex --help`` lists them, ``crossdex SUB --help`` shows
one's options). Where the console script is not installed, ``python -m crossdex.cli SUB ...`` is the same command
(e.g. under ``python -m torch.distributed.run ... -m crossdex.cli teacher ...``).

Each subcommand lives in a module of this package with ``add_arguments(parser)`` and ``run(args)``; only the chosen
one is imported, so ``crossdex --help`` is quick.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence
from types import ModuleType
from typing import Any

from crossdex.cli.common import UsageError

DESCRIPTION = ("Cross-embodiment dexterous grasping with reinforcement learning on MuJoCo Warp: one subcommand per "
               "task. 'crossdex SUB --help' shows a subcommand's options; 'python -m crossdex.cli SUB ...' is the "
               "same command where the console script is not installed.")
# subcommand -> (module of crossdex.cli, one-line description), in the order --help lists them
COMMANDS: dict[str, tuple[str, str]] = {
    "demo": ("demo", "one hand on the arm lifts the mug on the CPU, drawn as a strip"),
    "teacher": ("teacher", "train a state-based PPO teacher of one object with several hands"),
    "teachers": ("teachers", "train the teachers of several objects side by side on one device"),
    "distill": ("distill", "distil per-object teachers into one vision-based student"),
    "finetune": ("finetune", "finetune a pretrained policy on one (unseen) hand"),
    "eval": ("eval", "evaluate a checkpoint on any hands, unseen ones included"),
    "fall-report": ("fall_report", "where and how a checkpoint's objects fall off the table"),
    "approach-report": ("approach_report", "how far a checkpoint's hands get towards a grasp"),
    "export-model": ("export_model", "compact a teacher checkpoint into models/ and register it"),
    "retarget": ("retarget", "train (or publish) the eigengrasp retarget networks of hands"),
    "hand-check": ("hand_check", "URDF sanity report of hands (masses, inertias, joint limits, mimics)"),
    "derive-hand": ("derive_hand", "a new hand made from a registered one by removing fingers"),
    "objects": ("objects", "convex-decompose objects and sample their point clouds into the build cache"),
    "grasp-check": ("grasp_check", "can each hand lift an object with a scripted grasp?"),
    "start-states": ("start_states", "capture episode start states of the scripted grasp"),
    "render": ("render", "render each hand on the arm: runs/img/hands/<hand>.png and a montage"),
    "bench": ("bench", "env steps/s of the grasp env and its physics, optionally a breakdown of a step"),
    "tables": ("tables", "the paper-shaped result tables from result JSONs"),
    "publish": ("publish", "copy chosen local result JSONs and images into the published docs"),
}


def command_module(name: str) -> ModuleType:
    """The module of subcommand ``name`` (imported now: it imports the library it drives)."""
    return importlib.import_module(f"crossdex.cli.{COMMANDS[name][0]}")


def build_parser(command: str | None = None) -> tuple[argparse.ArgumentParser, dict[str, argparse.ArgumentParser]]:
    """The ``crossdex`` parser and its subparsers; only ``command``'s gets its arguments (the others' are not needed
    to list them, and importing every subcommand's library would take seconds)."""
    parser = argparse.ArgumentParser(prog="crossdex", description=DESCRIPTION)
    subs = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    parsers = {}
    for name, (_, help) in COMMANDS.items():
        if name != command:
            parsers[name] = subs.add_parser(name, help=help, description=help)
            continue
        module = command_module(name)
        # a subcommand that passes options on takes no abbreviations: a teacher's --object is not its --objects
        sub = subs.add_parser(name, help=help, description=module.__doc__,
                              allow_abbrev=not getattr(module, "PASS_THROUGH", False),
                              formatter_class=argparse.RawDescriptionHelpFormatter)
        module.add_arguments(sub)
        parsers[name] = sub
    return parser, parsers


def _command_of(argv: Sequence[str]) -> str | None:
    return next((a for a in argv if not a.startswith("-")), None)


def parse(argv: Sequence[str] | None = None) -> tuple[argparse.Namespace, argparse.ArgumentParser]:
    """``argv`` (without the program name; default ``sys.argv[1:]``) parsed, and the subcommand's parser. Bad usage
    exits with status 2; a subcommand with ``PASS_THROUGH`` gets the options it does not know as ``passed_on``."""
    argv = list(sys.argv[1:] if argv is None else argv)
    command = _command_of(argv)
    parser, parsers = build_parser(command if command in COMMANDS else None)
    args, extra = parser.parse_known_args(argv)
    sub = parsers[args.command]
    if getattr(command_module(args.command), "PASS_THROUGH", False):
        args.passed_on = extra
    elif extra:
        sub.error(f"unrecognized arguments: {' '.join(extra)}")
    return args, sub


def main(argv: Sequence[str] | None = None) -> Any:
    """Run one command line and return what its subcommand returns. Bad usage, found by argparse or by the
    subcommand (a :class:`UsageError`), exits with status 2 and one ``error:`` line under the subcommand's usage."""
    args, sub = parse(argv)
    try:
        return command_module(args.command).run(args)
    except UsageError as exc:
        sub.error(str(exc))


def console() -> int:
    """The ``crossdex`` console script: a :class:`CrossDexError` ends it with one ``error: ...`` line and exit
    status 1; a subcommand that returns an int exits with it."""
    from crossdex.errors import run_command

    status: list[Any] = []
    run_command(lambda: status.append(main()))
    return status[0] if status and isinstance(status[0], int) and not isinstance(status[0], bool) else 0
