"""Shared fixtures: compiled scenes are cached for the whole test run (compiling is the slow part). Whatever a test writes
with default paths goes to a temporary output root (``CROSSDEX_OUT``), never into the checkout's runs/."""

from __future__ import annotations

import argparse
import atexit
import functools
import importlib.util
import os
import shutil
import subprocess
import tempfile
from collections.abc import Callable
from pathlib import Path
from types import ModuleType
from typing import Any

TEST_OUTPUT_ROOT = tempfile.mkdtemp(prefix="crossdex-test-out-")
os.environ["CROSSDEX_OUT"] = TEST_OUTPUT_ROOT
atexit.register(shutil.rmtree, TEST_OUTPUT_ROOT, ignore_errors=True)

import crossdex  # noqa: F401  (first: it picks MuJoCo's headless GL backend before mujoco is imported)
import mujoco
import pytest

from crossdex.hands import hand_names
from crossdex.scene.builder import SceneInfo, build_scene_spec

ALL_HANDS = hand_names()
REPO = Path(__file__).resolve().parents[1]
TOOLS = REPO / "tools"


# Where a command with default paths could write into the checkout: the published results and images, the tables,
# the shipped models and the default output root.
PUBLISHED_PATHS = ("docs/results", "docs/img", "docs/results.md", "models", "runs")


def checkout_status() -> str:
    """What git sees in the published paths, ignored files included (a new file in runs/ shows here too)."""
    return subprocess.run(["git", "status", "--porcelain", "--ignored", "--untracked-files=all", "--",
                           *PUBLISHED_PATHS], cwd=REPO, capture_output=True, text=True, check=True).stdout


def command(name: str) -> Callable[[list[str]], Any]:
    """``crossdex <name> ARGS`` in this process, as a function of ARGS that returns what the subcommand returns."""
    from crossdex.cli import main

    return lambda argv: main([name, *argv])


def parsed(name: str, argv: list[str]) -> argparse.Namespace:
    """``crossdex <name> ARGV``'s options as argparse reads them (bad usage exits with status 2)."""
    from crossdex.cli import parse

    return parse([name, *argv])[0]


def load_tool(name: str) -> ModuleType:
    """The script ``tools/<name>.py`` imported as a module (its ``main(argv)`` is then callable in-process)."""
    spec = importlib.util.spec_from_file_location(name, TOOLS / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@functools.cache
def compiled_scene(hand: str, obj: str | None = None, **cfg_overrides) -> tuple[mujoco.MjModel, SceneInfo]:
    from crossdex.scene.config import load_scene_cfg

    spec, info = build_scene_spec(hand, obj, load_scene_cfg(**cfg_overrides))
    return spec.compile(), info


@pytest.fixture(params=ALL_HANDS)
def hand(request) -> str:
    return request.param
