"""Argument types and option groups that several subcommands share, and the usage error they raise."""

from __future__ import annotations

import argparse
import dataclasses
from collections.abc import Iterator
from contextlib import contextmanager
from typing import TYPE_CHECKING, Any, TypeVar

if TYPE_CHECKING:
    from crossdex.rl.start_state_options import StartStateOptions

T = TypeVar("T")


class UsageError(Exception):
    """A bad command line found after parsing: ``crossdex`` prints the subcommand's usage and this one line, exit
    status 2 (as argparse does for its own checks)."""


@contextmanager
def usage_errors(*kinds: type[BaseException]) -> Iterator[None]:
    """Turn the exceptions of ``kinds`` (default: every :class:`CrossDexError`) raised inside into a UsageError."""
    from crossdex.errors import CrossDexError

    try:
        yield
    except kinds or (CrossDexError,) as exc:
        raise UsageError(str(exc)) from None


def from_args(cls: type[T], args: argparse.Namespace, **given: Any) -> T:
    """Settings dataclass ``cls`` from the options of its fields' names, ``given`` in place of (or besides) them."""
    fields = dataclasses.fields(cls)  # type: ignore[arg-type]
    names = [f.name for f in fields if f.name not in given and hasattr(args, f.name)]
    return cls(**{n: getattr(args, n) for n in names}, **given)


def default_device() -> str:
    """``cuda:0`` where torch sees a GPU, else ``cpu``."""
    import torch

    return "cuda:0" if torch.cuda.is_available() else "cpu"


def positive_int(text: str) -> int:
    """An argparse ``type`` for counts that must be at least 1 (iterations, envs, episodes, save intervals)."""
    try:
        value = int(text)
    except ValueError:
        value = 0
    if value < 1:
        raise argparse.ArgumentTypeError(f"{text!r} is not a whole number of at least 1")
    return value


def float_list(text: str) -> tuple[float, ...]:
    """``--set-backs``: comma-separated distances in metres."""
    try:
        return tuple(float(s) for s in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: give comma-separated distances in m, e.g. 0.02,0.04") from None


def step_list(text: str) -> tuple[int, ...]:
    """``--contacts-at``: comma-separated control steps."""
    try:
        return tuple(int(s) for s in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: give comma-separated control steps, e.g. 479,560") from None


def add_overrides(p: argparse.ArgumentParser, flag: str, help: str) -> None:
    """A repeatable ``--env``/``--scene``/``--ppo KEY=VALUE ...`` option (a flag given twice adds to the first)."""
    p.add_argument(flag, nargs="*", action="extend", default=[], metavar="KEY=VALUE", help=help)


def add_episodes_argument(p: argparse.ArgumentParser, option: str = "--eval-episodes",
                          what: str = "episodes per hand") -> None:
    """The episode count of an evaluation (``None`` unless given: ``evaluation_episodes`` picks it)."""
    from crossdex.rl.evaluate import FULL_EPISODES

    p.add_argument(option, type=positive_int, default=None,
                   help=f"{what} (default: {FULL_EPISODES} on CUDA; on the CPU max(16, 2 x the envs per "
                        f"hand), at most {FULL_EPISODES})")


def add_eval_rules_argument(p: argparse.ArgumentParser, default: str = "consecutive") -> None:
    """``--eval-rules``: the success rules of a final evaluation."""
    p.add_argument("--eval-rules", default=default,
                   help="success rules of the final evaluation, comma-separated (GraspEnvCfg.success_rule: "
                        "consecutive, cumulative, forced_lift); the first gives metrics.success, every rule is "
                        "kept in metrics.by_success_rule")


def add_stop_at_argument(p: argparse.ArgumentParser) -> None:
    """``--stop-at UNIX_TIME``, for runs that must end by a known time."""
    p.add_argument("--stop-at", type=float, default=None, metavar="UNIX_TIME",
                   help="stop training by this wall-clock time (seconds since the epoch) if that comes before "
                        "--time-limit, whatever the env's set-up (kernel compilation) took; evaluation comes after")


def add_method_args(p: argparse.ArgumentParser) -> None:
    """``--method`` and one flag per ablation knob (``--objective``, ``--k``, ``--mount-randomization``, ...)."""
    from crossdex.rl.baselines import ablation_choices, ablation_names, method_names

    p.add_argument("--method", default=None, choices=method_names(),
                   help="paper method (cfg/baselines.yaml): sets the action space and observation flags")
    for name in ablation_names():
        p.add_argument(f"--{name.replace('_', '-')}", dest=name, default=None, choices=ablation_choices(name),
                       help=f"ablation: {name} (default: the method's / cfg/env.yaml's)")


def ablations(args: argparse.Namespace) -> dict[str, str]:
    """The ablation flags of :func:`add_method_args` that were given."""
    from crossdex.rl.baselines import ablation_names

    return {n: getattr(args, n) for n in ablation_names() if getattr(args, n, None) is not None}


def add_start_state_args(p: argparse.ArgumentParser) -> None:
    """The start-state options of distillation and finetuning (``crossdex.rl.start_state_options``)."""
    p.add_argument("--start-state-fraction", type=float, default=0.0,
                   help="share of the training resets that start from a captured state of the object (a curriculum)")
    p.add_argument("--start-stages", default=None,
                   help="stages of those states, comma-separated: reach, approach, pregrasp, grasp (default: all in "
                        "training; pregrasp,grasp with --eval-from-start-states)")
    p.add_argument("--eval-from-start-states", action="store_true",
                   help="the final evaluation starts every episode from a captured state (a diagnostic)")


def start_state_options(args: argparse.Namespace) -> StartStateOptions:
    """The :class:`StartStateOptions` of :func:`add_start_state_args`'s flags (a bad stage is a usage error)."""
    from crossdex.envs.start_states import parse_stages
    from crossdex.rl.start_state_options import StartStateOptions

    try:
        stages = None if args.start_stages is None else parse_stages(args.start_stages)
    except ValueError as exc:
        raise UsageError(f"--start-stages: {exc}") from None
    return StartStateOptions(args.start_state_fraction, stages, args.eval_from_start_states)
