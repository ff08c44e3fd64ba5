"""Draw the first three GRAB (k=9) eigengrasps at min / mean / max on the default skeleton.

Usage: ``python tools/plot_eigengrasps.py [--out runs/img/eigengrasps.png]``
"""

from __future__ import annotations

import argparse
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import torch  # noqa: E402

from crossdex.errors import run_command  # noqa: E402
from crossdex.paths import output_dir  # noqa: E402
from crossdex.human import forward_kinematics, load_grab_eigengrasp  # noqa: E402
from crossdex.human.skeleton import FINGERS, MANO_KEYPOINT_NAMES, default_skeleton  # noqa: E402

COLORS = dict(zip(FINGERS, ("tab:red", "tab:orange", "tab:green", "tab:blue", "tab:purple")))
CHAINS = {
    f: [MANO_KEYPOINT_NAMES.index(n) for n in ("wrist", f"{f}1", f"{f}2", f"{f}3", f"{f}_tip")]
    for f in FINGERS
}


def _display(p: np.ndarray) -> np.ndarray:
    """Hand frame -> plot frame (a rotation): fingers along +X, thumb toward +Y, back of hand up (+Z)."""
    return np.stack([-p[..., 0], p[..., 2], p[..., 1]], axis=-1)


def draw(ax, kp: np.ndarray, rest: np.ndarray, elev: float = 20.0, azim: float = 60.0) -> None:
    """Bones of ``kp`` (21, 3) in finger colours over the flat rest hand in grey (palm faces down)."""
    kp, rest = _display(kp), _display(rest)
    for f, ids in reversed(CHAINS.items()):  # thumb last: matplotlib does not depth-sort lines
        ax.plot(*rest[ids].T, color="0.75", lw=1)
        ax.plot(*kp[ids].T, color=COLORS[f], lw=2.5, marker="o", ms=2.5, label=f)
    ax.scatter(*kp[0], color="k", s=15)
    ax.set_xlim(-0.01, 0.19), ax.set_ylim(-0.09, 0.11), ax.set_zlim(-0.15, 0.05)
    ax.set_box_aspect((1, 1, 1))
    ax.view_init(elev=elev, azim=azim)
    ax.set_xticklabels([]), ax.set_yticklabels([]), ax.set_zticklabels([])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    default = output_dir("img", "eigengrasps.png")
    parser.add_argument("--out", type=Path, default=default)
    args = parser.parse_args()
    eg = load_grab_eigengrasp(9)
    skel = default_skeleton()
    rest = skel.rest_keypoints
    fig = plt.figure(figsize=(10, 10))
    for row in range(3):
        cells = (("min", eg.min_values[row]), ("mean", 0.0), ("max", eg.max_values[row]))
        for col, (label, value) in enumerate(cells):
            w = torch.zeros(eg.k)
            w[row] = value
            kp = forward_kinematics(eg.reconstruct(w), skel).numpy()
            ax = fig.add_subplot(3, 3, 3 * row + col + 1, projection="3d")
            draw(ax, kp, rest)
            ax.set_title(f"eigengrasp {row + 1}: {label} (w={float(value):+.1f})", fontsize=10)
    fig.axes[0].legend(loc="upper left", fontsize=7)
    fig.suptitle(
        "GRAB eigengrasps (k=9) on the default skeleton, one coordinate varied, others 0\n"
        "grey: flat rest hand; seen from the thumb side, palm facing down, wrist = black dot",
        fontsize=11,
    )
    fig.tight_layout()
    args.out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.out, dpi=90)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    run_command(main)
