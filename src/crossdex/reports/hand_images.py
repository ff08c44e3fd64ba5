"""Each hand on the RM65 arm over the table with an object, rendered: ``<out>/<hand>.png`` and a montage."""

from __future__ import annotations

import time
from collections.abc import Sequence
from pathlib import Path

import crossdex  # noqa: F401  (first: it picks the headless GL backend before mujoco is imported)
import mujoco
import numpy as np

from crossdex.render import SHOWCASE_ARM_POSE, render_frame, save_png
from crossdex.scene.builder import ARM_JOINTS, build_scene_spec
from crossdex.scene.config import load_scene_cfg
from crossdex.scene.ik import reach


def render_hand(hand: str, obj: str) -> np.ndarray:
    """``hand`` on the arm in the showcase pose, its palm 20 cm over ``obj``, from the close-up camera."""
    spec, info = build_scene_spec(hand, obj)
    m = spec.compile()
    d = mujoco.MjData(m)
    for name, q in zip(ARM_JOINTS, SHOWCASE_ARM_POSE):
        d.qpos[m.jnt_qposadr[m.joint(name).id]] = q
    reach(m, d, info.palm_site, np.asarray(load_scene_cfg().object_pos) + [0.0, 0.0, 0.2])
    mujoco.mj_forward(m, d)
    return render_frame(m, d, camera="closeup")


def render_hands(hands: Sequence[str], obj: str, out: Path) -> Path:
    """One image per hand in ``out`` and ``out/all_hands.png``, three hands a row; returns the montage's path."""
    images = []
    for hand in hands:
        t0 = time.time()
        image = render_hand(hand, obj)
        path = save_png(image, out / f"{hand}.png")
        images.append(image)
        print(f"{hand}: {path} ({time.time() - t0:.1f} s)")
    rows = [np.concatenate(images[i:i + 3], axis=1) for i in range(0, len(images), 3)]
    if len(rows) > 1 and rows[-1].shape != rows[0].shape:
        pad = np.full_like(rows[0], 255)
        pad[:, : rows[-1].shape[1]] = rows[-1]
        rows[-1] = pad
    return save_png(np.concatenate(rows, axis=0), out / "all_hands.png")
