"""Eigengrasp -> human skeleton -> retargeted robot hand, one figure per hand (docs/img/retarget_<hand>.png).

Usage: ``python tools/plot_retarget.py [--hand all] [--out-dir runs/img]``

Top row: the human hand (default skeleton) for a few GRAB k=9 eigengrasp coordinates, scaled by the
hand's ``retarget.scale``; bottom row: the robot hand retargeted by the DexPilot optimizer (solid)
and, when a trained network exists in the cache, by the network (dashed), with the human
fingertip targets as crosses. Everything is drawn in the human-aligned palm frame (the robot
palm frame rotated back by ``R^T``), relative to the palm centre: fingers along +X, thumb toward
+Y, back of the hand up.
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
from crossdex.hands import load_hand, resolve_hands  # noqa: E402
from crossdex.human import forward_kinematics, load_grab_eigengrasp  # noqa: E402
from crossdex.human.skeleton import FINGERS, MANO_KEYPOINT_NAMES  # noqa: E402
from crossdex.retarget.frames import human_palm_centre, human_to_robot_rotation, human_tip_ids  # noqa: E402
from crossdex.retarget.optimizer import RetargetOptimizer  # noqa: E402

COLORS = dict(zip(FINGERS, ("tab:red", "tab:orange", "tab:green", "tab:blue", "tab:purple")))
HUMAN_CHAINS = {f: [MANO_KEYPOINT_NAMES.index(n) for n in ("wrist", f"{f}1", f"{f}2", f"{f}3", f"{f}_tip")]
                for f in FINGERS}
LIM = 0.13


def _display(p: np.ndarray) -> np.ndarray:
    """MANO-aligned frame -> plot frame: fingers along +X, thumb toward +Y, back of hand up (+Z)."""
    return np.stack([-p[..., 0], p[..., 2], p[..., 1]], axis=-1)


def _axes(ax, title: str) -> None:
    ax.set_xlim(-0.06, 0.2), ax.set_ylim(-0.11, 0.15), ax.set_zlim(-0.2, 0.06)
    ax.set_box_aspect((1, 1, 1))
    ax.view_init(elev=15, azim=-70)
    ax.set_xticklabels([]), ax.set_yticklabels([]), ax.set_zticklabels([])
    ax.set_title(title, fontsize=9)


def cases(k: int = 9) -> list[tuple[str, torch.Tensor]]:
    eg = load_grab_eigengrasp(k)
    out = [("w = 0 (mean pose)", torch.zeros(k))]
    for i in range(3):
        w = torch.zeros(k)
        w[i] = eg.max_values[i]
        out.append((f"w{i + 1} = max ({float(w[i]):+.1f})", w))
    w = torch.zeros(k)
    w[0], w[1] = eg.max_values[0], 0.6 * eg.max_values[1]
    out.append(("w1 = max, w2 = 0.6 max", w))
    return [(t, eg.reconstruct(w)) for t, w in out]


def plot_hand(hand: str, out_dir: Path) -> Path:
    cfg = load_hand(hand)
    opt = RetargetOptimizer(hand, "dexpilot")
    kin = opt.kin
    rot = torch.as_tensor(human_to_robot_rotation(cfg))
    net = None
    try:
        from crossdex.retarget.network import load_retarget_net

        net = load_retarget_net(hand)
    except Exception:
        pass
    poses = cases()
    pose45 = torch.stack([p for _, p in poses]).double()
    kp = forward_kinematics(pose45)
    human = (kp - human_palm_centre(kp)[:, None]) * opt.scale  # MANO frame, scaled, palm centre at 0
    res = opt.retarget(pose45)
    q_net = None
    if net is not None:
        with torch.no_grad():
            q_net = net(pose45.float()).double()[:, : kin.num_actuated]
    chains = kin.finger_chains()
    fingers = FINGERS[: kin.num_fingers]
    tip_ids = human_tip_ids(kin.num_fingers)

    def robot_points(q):
        links = kin.link_positions(q) @ rot  # back to the MANO-aligned frame (R^T p)
        tips = kin.points(q) @ rot
        return links.numpy(), tips.numpy()

    links, tips = robot_points(res.q)
    links_n, tips_n = robot_points(q_net) if q_net is not None else (None, None)
    n = len(poses)
    fig = plt.figure(figsize=(3.6 * n, 7.6))
    for c, (title, _) in enumerate(poses):
        ax = fig.add_subplot(2, n, c + 1, projection="3d")
        h = _display(human[c].numpy())
        for f in reversed(FINGERS):
            ax.plot(*h[HUMAN_CHAINS[f]].T, color=COLORS[f], lw=2, marker="o", ms=2)
        ax.scatter(*h[0], color="0.5", s=12)
        ax.scatter(0, 0, 0, color="k", s=12)
        _axes(ax, f"human x{opt.scale:.2f}: {title}")
        ax = fig.add_subplot(2, n, n + c + 1, projection="3d")
        for j, f in enumerate(fingers):
            path = np.concatenate([np.zeros((1, 3)), links[c][chains[j]], tips[c][j : j + 1]])
            ax.plot(*_display(path).T, color=COLORS[f], lw=2.2, marker="o", ms=2)
            if links_n is not None:
                pn = np.concatenate([np.zeros((1, 3)), links_n[c][chains[j]], tips_n[c][j : j + 1]])
                ax.plot(*_display(pn).T, color=COLORS[f], lw=1, ls="--")
            ax.scatter(*_display(human[c, tip_ids[j]].numpy()), color=COLORS[f], marker="x", s=30)
        ax.scatter(0, 0, 0, color="k", s=12)
        _axes(ax, f"{hand}: DexPilot optimizer" + (" (--- net)" if links_n is not None else ""))
    fig.suptitle(f"{hand}: GRAB k=9 eigengrasp -> human skeleton -> robot joints (palm centre = black dot, "
                 f"human wrist = grey; x = human fingertip targets); seen from the little-finger side, palm down",
                 fontsize=10)
    fig.tight_layout()
    out_dir.mkdir(parents=True, exist_ok=True)
    path = out_dir / f"retarget_{hand}.png"
    fig.savefig(path, dpi=80)
    plt.close(fig)
    return path


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--hand", default="all")
    parser.add_argument("--out-dir", type=Path, default=output_dir("img"))
    args = parser.parse_args()
    torch.set_num_threads(1)
    for hand in resolve_hands(args.hand):
        print(f"wrote {plot_hand(hand, args.out_dir)}")


if __name__ == "__main__":
    run_command(main)
