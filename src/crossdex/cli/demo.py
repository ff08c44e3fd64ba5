"""The README's first command (``make demo``): one hand on the arm lifts the mug on the CPU, drawn as a strip.

1. convex-decomposes the object with CoACD (cached) and compiles the hand's scene;
2. drives one MuJoCo Warp world on device "cpu": with a trained teacher of the object (``--policy PATH``, or by
   default the one ``models/manifest.json`` lists for it) that policy from the rest pose; without one the scripted
   top-down power grasp of ``make grasp-check`` (IK waypoints for the arm, GRAB's first eigengrasp from open to closed
   through the hand's shipped retarget network, then a lift to the goal height);
3. writes ``runs/results/demo-<hand>-<object>-<date>.json`` (what drove the hand, whether the object was lifted, the
   step rate) and ``runs/img/demo.png``, ``--frames`` views of the world side by side
   (``make publish FILES=runs/img/demo.png`` makes it the README's image).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from crossdex.cli.common import UsageError
from crossdex.demo import run_demo
from crossdex.paths import output_dir


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--hand", default="shadow")
    p.add_argument("--object", default="025_mug")
    p.add_argument("--policy", default="auto",
                   help="auto: the object's teacher in models/ if there is one, else the scripted grasp; 'scripted'; "
                        "or a teacher checkpoint or models/ file")
    p.add_argument("--steps", type=int, default=300, help="control steps of a policy's rollout")
    p.add_argument("--frames", type=int, default=5, help="views in the strip")
    p.add_argument("--image", type=Path, default=output_dir("img", "demo.png"))
    p.add_argument("--out-dir", type=Path, default=None, help="where the result JSON goes (default runs/results)")


def run(args: argparse.Namespace) -> dict:
    if args.frames < 1 or args.steps < 1:
        raise UsageError(f"--frames {args.frames} and --steps {args.steps} must be at least 1")
    return run_demo(args.hand, args.object, args.policy, args.steps, args.frames, args.image, args.out_dir)
