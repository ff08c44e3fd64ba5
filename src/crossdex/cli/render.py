"""Render each hand on the RM65 arm over the table with a box: runs/img/hands/<hand>.png and a montage
(``make publish FILES="runs/img/hands/*.png"`` puts them into docs/img/hands/)."""

from __future__ import annotations

import argparse
from pathlib import Path

from crossdex.hands import hand_names
from crossdex.paths import output_dir
from crossdex.reports.hand_images import render_hands


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--hands", default="all")
    p.add_argument("--object", default="box")
    p.add_argument("--out", default=str(output_dir("img", "hands")))


def run(args: argparse.Namespace) -> Path:
    hands = hand_names() if args.hands == "all" else args.hands.split(",")
    return render_hands(hands, args.object, Path(args.out))
