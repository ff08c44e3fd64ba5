"""Compact a teacher checkpoint for ``models/`` (its actor in fp16, a few MB) and register it in
``models/manifest.json`` with the result JSON that scored it (``crossdex.rl.model_file``).

    crossdex export-model --ckpt runs/teacher/025_mug/model_999.pt --name teacher-025_mug --result <teacher_eval.json>
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from crossdex.cli.common import UsageError
from crossdex.rl.model_file import export_model
from crossdex.shipped import MODELS_DIR


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--ckpt", type=Path, required=True, help="a teacher checkpoint (model_<iter>.pt, slim or full)")
    p.add_argument("--name", required=True, help="file name in models/, e.g. teacher-025_mug (.pt is added)")
    p.add_argument("--result", type=Path, default=None, help="the teacher_eval JSON that scored this checkpoint")
    p.add_argument("--models-dir", type=Path, default=MODELS_DIR)


def run(args: argparse.Namespace) -> dict[str, Any]:
    if args.result is not None and not args.result.is_file():
        raise UsageError(f"--result {args.result}: no such file")
    return export_model(args.ckpt, args.name, args.result, args.models_dir)
