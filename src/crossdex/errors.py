"""Exceptions with one-line messages that name the bad value and what would be valid."""

from __future__ import annotations

from collections.abc import Callable, Iterable
from typing import Any


class CrossDexError(Exception):
    """Base class of every error this project raises on purpose."""


class AssetError(CrossDexError):
    """A required asset (root, URDF, mesh) is missing or malformed."""


class ConfigError(CrossDexError):
    """A configuration file or value is invalid."""


class UnknownNameError(CrossDexError, KeyError):
    """A name (hand, object, objective, ...) is not one of the valid choices."""

    def __init__(self, kind: str, name: str, valid: Iterable[str]):
        self.kind, self.name, self.valid = kind, name, sorted(valid)
        super().__init__(f"unknown {kind} {name!r}; valid: {', '.join(self.valid)}")

    def __str__(self) -> str:  # KeyError would quote the message otherwise
        return self.args[0]


def run_command(main: Callable[[], Any]) -> None:
    """Run a command's ``main``: a :class:`CrossDexError` (bad hand, object, config key, asset, checkpoint) ends
    the process with one line ``error: ...`` on stderr and exit status 1 instead of a traceback."""
    try:
        main()
    except CrossDexError as exc:
        raise SystemExit(f"error: {exc}") from None
