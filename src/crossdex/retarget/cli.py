"""``make retarget HAND=...``: sample eigengrasp poses, label them with the optimizer, train the network.

    python -m crossdex.retarget.cli --hand shadow [--k 9] [--objective dexpilot|vector|position]
                                    [--samples 50000] [--epochs 200] [--workers 1]

    python -m crossdex.retarget.cli --publish --hand all [--k 9] [--objective dexpilot]

``--hand`` takes a name, a comma-separated list, ``train``, ``test`` or ``all``. Writes
``net-k<k>-<objective>.pt`` (state dict) and ``.json`` (card, with ``inputs_sha256``: the fingerprint of the hand's
YAML, URDFs, eigengrasp file, k and objective) to ``cache_dir("retarget", hand)``, and a ``retarget_train`` result
JSON (labelling speed, held-out error) to docs/results/. ``--publish`` trains nothing: it copies the cache's nets to
``models/retarget/<hand>/`` and enters them in ``models/manifest.json`` (``crossdex.retarget.publish``), refusing a
net built from other inputs than the current ones.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import torch

from crossdex.config import positive_int
from crossdex.errors import CrossDexError
from crossdex.hands import resolve_hands
from crossdex.progress import progress_line
from crossdex.results import write_result
from crossdex.retarget.dataset import build_dataset, check_k
from crossdex.retarget.objectives import OBJECTIVES
from crossdex.retarget.optimizer import SOLVERS, OptimizerCfg


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    p = argparse.ArgumentParser(prog="python -m crossdex.retarget.cli", description=__doc__.splitlines()[0])
    p.add_argument("--hand", required=True, help="hand name, comma list, train, test or all")
    p.add_argument("--k", type=int, default=9, help="eigengrasp components used for sampling (1, 3, 9, 18, 36, 45)")
    p.add_argument("--objective", default="dexpilot", help=f"one of {', '.join(OBJECTIVES)}")
    p.add_argument("--samples", type=positive_int, default=50000)
    p.add_argument("--epochs", type=positive_int, default=200)
    p.add_argument("--batch", type=positive_int, default=256)
    p.add_argument("--lr", type=float, default=1e-3)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--workers", type=int, default=1, help="labelling processes (one thread each)")
    p.add_argument("--threads", type=int, default=1, help="torch threads of the main process")
    p.add_argument("--solver", default="osqp", help=f"QP solver, one of {', '.join(SOLVERS)}")
    p.add_argument("--device", default="cpu", help="training device")
    p.add_argument("--no-cache", action="store_true", help="relabel even if a cached data set exists")
    p.add_argument("--results-dir", type=Path, default=None, help="where the retarget_train JSON goes (docs/results)")
    p.add_argument("--no-result", action="store_true", help="write no result JSON")
    p.add_argument("--publish", action="store_true",
                   help="train nothing: ship the cache's nets in models/retarget (and models/manifest.json)")
    p.add_argument("--models-dir", type=Path, default=None, help="where --publish writes (models/)")
    return p.parse_args(argv)


# Figures of a training card that go into the ``retarget_train`` result JSON.
RESULT_KEYS = ("samples", "label_seconds", "label_poses_per_s", "labels_from_cache", "train_seconds", "val_mse_rad2",
               "fingertip_err_mm", "fingertip_err_mm_p95", "best_epoch", "val_samples", "wall_seconds")


def publish_nets(args: argparse.Namespace) -> list[dict]:
    from crossdex.retarget.publish import publish

    entries = publish(resolve_hands(args.hand), args.k, args.objective, args.models_dir)
    for e in entries:
        err = "?" if e["fingertip_err_mm"] is None else f"{e['fingertip_err_mm']:.1f}"
        print(f"[{e['hand']}] shipped {e['file']} ({e['bytes'] / 2**20:.1f} MiB, {e['samples']} labels, "
              f"fingertip error {err} mm, inputs {e['inputs_sha256'][:12]})", flush=True)
    return entries


def run(args: argparse.Namespace) -> list[dict]:
    from crossdex.retarget.network import net_inputs, save_retarget_net, train_retarget_net

    torch.set_num_threads(max(1, args.threads))
    hands = resolve_hands(args.hand)
    check_k(args.k)
    if args.objective not in OBJECTIVES:
        from crossdex.errors import UnknownNameError

        raise UnknownNameError("retargeting objective", args.objective, OBJECTIVES)
    if args.publish:
        return publish_nets(args)
    cfg = OptimizerCfg(solver=args.solver)
    cards = []
    for hand in hands:
        t0 = time.perf_counter()
        inputs = net_inputs(hand, args.k, args.objective)  # read before labelling: what this net is built from
        print(f"[{hand}] labelling {args.samples} poses (k={args.k}, {args.objective}, {args.solver})", flush=True)

        def progress(done: int, total: int, sec: float, hand: str = hand) -> None:
            print(f"[{hand}]   {progress_line(done, total, sec, 'poses')} ({done / max(sec, 1e-9):.0f} poses/s)",
                  flush=True)

        t_data = time.perf_counter()
        data = build_dataset(hand, args.k, args.objective, args.samples, args.seed, cfg, workers=args.workers,
                             use_cache=not args.no_cache, progress=progress)
        cached = time.perf_counter() - t_data < 0.5 * data.label_seconds
        print(f"[{hand}] labels: {data.label_seconds:.0f} s{' (from the cache)' if cached else ''}; "
              f"training {args.epochs} epochs", flush=True)
        net, metrics = train_retarget_net(data, epochs=args.epochs, batch=args.batch, lr=args.lr, seed=args.seed,
                                          device=args.device,
                                          log=lambda m, hand=hand: print(f"[{hand}]   {m}", flush=True))
        card = {
            "samples": args.samples,
            "epochs": args.epochs,
            "batch": args.batch,
            "lr": args.lr,
            "seed": args.seed,
            "solver": args.solver,
            "train_device": args.device,
            "torch_threads": torch.get_num_threads(),
            "val_mse_rad2": metrics["val_mse_rad2"],
            "fingertip_err_mm": metrics["fingertip_err_mm"],
            "fingertip_err_mm_p95": metrics["fingertip_err_mm_p95"],
            "best_epoch": metrics["best_epoch"],
            "val_samples": metrics["val_samples"],
            "label_seconds": round(data.label_seconds, 1),
            "labels_from_cache": cached,  # then wall_seconds excludes the labelling
            "label_poses_per_s": round(args.samples / max(data.label_seconds, 1e-9), 1),
            "train_seconds": round(metrics["train_seconds"], 1),
            "wall_seconds": round(time.perf_counter() - t0, 1),
            "mean_optimizer_cost": float(data.cost.mean()),
        }
        card["workers"] = args.workers
        card["inputs"] = inputs  # save_retarget_net adds their fingerprint, inputs_sha256
        wpath, cpath = save_retarget_net(net, card, hand, args.k, args.objective)
        if not args.no_result:
            result = write_result("retarget_train", f"{hand}-k{args.k}-{args.objective}",
                                  {"hand": hand, **{k: card[k] for k in RESULT_KEYS}},
                                  {"k": args.k, "objective": args.objective, "solver": args.solver,
                                   **{k: card[k] for k in ("samples", "epochs", "batch", "lr", "seed", "workers",
                                                           "train_device", "torch_threads")}},
                                  device=args.device, wall_s=card["wall_seconds"], out_dir=args.results_dir)
            print(f"[{hand}] result: {result}", flush=True)
        print(f"[{hand}] val MSE {metrics['val_mse_rad2']:.5f} rad^2, "
              f"fingertip error {metrics['fingertip_err_mm']:.2f} mm "
              f"(net vs optimizer, held out); wrote {wpath} and {cpath.name}", flush=True)
        cards.append(card)
    return cards


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    try:
        run(args)
    except CrossDexError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
