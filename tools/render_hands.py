"""Render each hand on the RM65 arm over the table with a box: runs/img/hands/<hand>.png and a montage
(``make publish FILES="runs/img/hands/*.png"`` puts them into docs/img/hands/)."""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import crossdex  # noqa: F401  (first: it picks the headless GL backend before mujoco is imported)
import mujoco
import numpy as np

from crossdex.errors import run_command
from crossdex.hands import hand_names
from crossdex.paths import output_dir
from crossdex.render import SHOWCASE_ARM_POSE, render_frame, save_png
from crossdex.scene.builder import ARM_JOINTS, build_scene_spec
from crossdex.scene.config import load_scene_cfg
from crossdex.scene.ik import reach


def render_hand(hand: str, obj: str) -> np.ndarray:
    spec, info = build_scene_spec(hand, obj)
    m = spec.compile()
    d = mujoco.MjData(m)
    for name, q in zip(ARM_JOINTS, SHOWCASE_ARM_POSE):
        d.qpos[m.jnt_qposadr[m.joint(name).id]] = q
    reach(m, d, info.palm_site, np.asarray(load_scene_cfg().object_pos) + [0.0, 0.0, 0.2])
    mujoco.mj_forward(m, d)
    return render_frame(m, d, camera="closeup")


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--hands", default="all")
    parser.add_argument("--object", default="box")
    parser.add_argument("--out", default=str(output_dir("img", "hands")))
    args = parser.parse_args(argv)
    hands = hand_names() if args.hands == "all" else args.hands.split(",")
    images = []
    for hand in hands:
        t0 = time.time()
        image = render_hand(hand, args.object)
        path = save_png(image, Path(args.out) / f"{hand}.png")
        images.append(image)
        print(f"{hand}: {path} ({time.time() - t0:.1f} s)")
    rows = [np.concatenate(images[i:i + 3], axis=1) for i in range(0, len(images), 3)]
    if len(rows) > 1 and rows[-1].shape != rows[0].shape:
        pad = np.full_like(rows[0], 255)
        pad[:, : rows[-1].shape[1]] = rows[-1]
        rows[-1] = pad
    save_png(np.concatenate(rows, axis=0), Path(args.out) / "all_hands.png")


if __name__ == "__main__":
    run_command(main)
