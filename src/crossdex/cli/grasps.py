"""The options of the subcommands that run the scripted grasp (``grasp-check``, ``start-states``)."""

from __future__ import annotations

import argparse
from typing import Any

from crossdex.cli.common import UsageError, add_overrides, float_list
from crossdex.errors import CrossDexError
from crossdex.grasps.scripted import APPROACHES, HAND_POSES, grasp_inputs
from crossdex.scene.config import SceneCfg


def add_grasp_args(p: argparse.ArgumentParser, copies: int) -> None:
    """Object, hands, set-backs, envs per set-back (default ``copies``), device, scene overrides, stand-in nets,
    approach and hand pose."""
    p.add_argument("--object", default="025_mug")
    p.add_argument("--hands", default="train",
                   help="'train' (the registry's training hands), 'test', 'all' or comma-separated names")
    p.add_argument("--set-backs", type=float_list, default=(0.02, 0.04, 0.06),
                   help="palm behind the centre along the finger axis (m), comma-separated")
    p.add_argument("--copies", type=int, default=copies, help="envs per set-back and hand, each with its own noise")
    p.add_argument("--device", default="cpu")
    add_overrides(p, "--scene", "cfg/scene.yaml overrides, e.g. substeps=2 contact_solref=[0.02,1.0]")
    p.add_argument("--allow-standin-retarget", action="store_true", help="no trained retarget nets (tests)")
    p.add_argument("--approach", choices=APPROACHES, default="top",
                   help="top: palm down over the object; side: palm towards it from the arm's side, fingers "
                        "horizontal (tall objects)")
    p.add_argument("--hand-pose", choices=HAND_POSES, default="power",
                   help="power: GRAB's first eigengrasp, open to closed; pinch (top only): the mean pose to a "
                        "thumb-index pinch placed at the object (thin objects)")


def grasp_args(args: argparse.Namespace) -> tuple[list[str], dict[str, Any], SceneCfg]:
    """The checked hands, scene overrides and scene of :func:`add_grasp_args`'s options (bad ones: usage errors)."""
    try:
        return grasp_inputs(args.object, args.hands, args.scene, args.approach, args.hand_pose, args.copies)
    except (CrossDexError, ValueError) as exc:
        raise UsageError(str(exc)) from None
