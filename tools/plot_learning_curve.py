"""Learning curve of a teacher run from its tensorboard events: success per hand and reward terms vs samples.

    python tools/plot_learning_curve.py runs/teacher/025_mug [--out runs/img/teacher_curve-025_mug.png]

Reads every ``events.out.tfevents.*`` under the run folder (a resumed run adds files; later steps win), so the
curve spans every resumed part of the run. Samples per iteration come from ``--samples-per-iter`` (envs x steps per
env, 8192 x 8 by default).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from crossdex.errors import run_command  # noqa: E402
from crossdex.paths import output_dir  # noqa: E402


def read_scalars(run_dir: Path) -> dict[str, dict[int, float]]:
    """Tag -> {iteration: value} over all event files of ``run_dir`` (oldest file first)."""
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    files = sorted(run_dir.rglob("events.out.tfevents.*"), key=lambda p: p.stat().st_mtime)
    if not files:
        raise SystemExit(f"no tensorboard event files under {run_dir}")
    out: dict[str, dict[int, float]] = {}
    for f in files:
        acc = EventAccumulator(str(f), size_guidance={"scalars": 0})
        acc.Reload()
        for tag in acc.Tags()["scalars"]:
            out.setdefault(tag, {}).update({e.step: e.value for e in acc.Scalars(tag)})
    return out


def smooth(values: list[float], window: int) -> list[float]:
    out, acc = [], []
    for v in values:
        acc.append(v)
        if len(acc) > window:
            acc.pop(0)
        out.append(sum(acc) / len(acc))
    return out


def plot_group(ax, scalars: dict[str, dict[int, float]], prefix: str, samples_per_iter: int, window: int) -> None:
    """One line per tag ``<prefix>/<name>``, smoothed, against samples (millions), labelled ``<name>``."""
    for tag in sorted(t for t in scalars if t.startswith(prefix + "/")):
        steps = sorted(scalars[tag])
        ax.plot([s * samples_per_iter / 1e6 for s in steps], smooth([scalars[tag][s] for s in steps], window),
                label=tag.split("/", 1)[1])


def plot(scalars: dict[str, dict[int, float]], samples_per_iter: int, title: str, out: Path, window: int) -> Path:
    fig, (ax_s, ax_r) = plt.subplots(1, 2, figsize=(11, 4))
    plot_group(ax_s, scalars, "Success", samples_per_iter, window)
    ax_s.set(xlabel="samples (M)", ylabel="success rate of finished episodes", ylim=(0, 1), title=title)
    ax_s.legend(loc="upper left")
    plot_group(ax_r, scalars, "Episode_Reward", samples_per_iter, window)
    ax_r.set(xlabel="samples (M)", ylabel="episode sum", title="reward terms per episode")
    ax_r.legend(loc="lower right")
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("run_dir", type=Path)
    p.add_argument("--out", type=Path, default=None, help="default: runs/img/teacher_curve-<run folder name>.png")
    p.add_argument("--samples-per-iter", type=int, default=8192 * 8)
    p.add_argument("--smooth", type=int, default=10, help="moving-average window in iterations")
    args = p.parse_args(argv)
    if not args.run_dir.is_dir():
        sys.exit(f"run folder {args.run_dir} does not exist")
    scalars = read_scalars(args.run_dir)
    if not any(t.startswith("Success/") for t in scalars):
        sys.exit(f"{args.run_dir}: no Success/<hand> scalars in the event files (is it a teacher run?)")
    out = args.out or output_dir("img", f"teacher_curve-{args.run_dir.name}.png")
    print(plot(scalars, args.samples_per_iter, args.run_dir.name, out, args.smooth))


if __name__ == "__main__":
    run_command(main)
