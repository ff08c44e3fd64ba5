"""Copy chosen local outputs into the published docs (``make publish FILES=...``), the one way they change.

    crossdex publish runs/results/teacher_eval-025_mug-20261224T120000.json runs/img/demo.png

A result JSON (checked: every field of docs/results-format.md) goes to docs/results/ under its own name and never
replaces a different published file; an image goes to docs/img/, under its path below runs/img/ (so
runs/img/hands/leap.png replaces docs/img/hands/leap.png). Every file is checked before any is copied.
Afterwards ``make tables PUBLISH=1`` regenerates docs/results.md.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from crossdex.publish import publish


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("files", nargs="+", type=Path)


def run(args: argparse.Namespace) -> list[Path]:
    return publish(args.files)
