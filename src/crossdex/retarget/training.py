"""Sample eigengrasp poses, label them with the optimizer and train each hand's retarget network
(``crossdex retarget``); or publish the cache's nets in ``models/retarget`` (``--publish``).

Writes ``net-k<k>-<objective>.pt`` (state dict) and ``.json`` (card, with ``inputs_sha256``: the fingerprint of the
hand's YAML, URDFs, eigengrasp file, k and objective) to ``cache_dir("retarget", hand)``, and a ``retarget_train``
result JSON (labelling speed, held-out error) to docs/results/.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

import torch

from crossdex.hands import resolve_hands
from crossdex.progress import progress_line
from crossdex.results import write_result
from crossdex.retarget.dataset import build_dataset, check_k
from crossdex.retarget.objectives import OBJECTIVES
from crossdex.retarget.optimizer import OptimizerCfg


@dataclass(frozen=True)
class RetargetSettings:
    """One ``crossdex retarget`` run: the hands (a name, comma list, train, test or all), eigengrasp components k,
    objective, labels and training; ``publish`` trains nothing and ships the cache's nets to ``models_dir``."""

    hand: str
    k: int = 9
    objective: str = "dexpilot"
    samples: int = 50000
    epochs: int = 200
    batch: int = 256
    lr: float = 1e-3
    seed: int = 0
    workers: int = 1
    threads: int = 1
    solver: str = "osqp"
    device: str = "cpu"
    no_cache: bool = False
    results_dir: Path | None = None
    no_result: bool = False
    publish: bool = False
    models_dir: Path | None = None


# Figures of a training card that go into the ``retarget_train`` result JSON.
RESULT_KEYS = ("samples", "label_seconds", "label_poses_per_s", "labels_from_cache", "train_seconds", "val_mse_rad2",
               "fingertip_err_mm", "fingertip_err_mm_p95", "best_epoch", "val_samples", "wall_seconds")


def publish_nets(args: RetargetSettings) -> list[dict]:
    from crossdex.retarget.publish import publish

    entries = publish(resolve_hands(args.hand), args.k, args.objective, args.models_dir)
    for e in entries:
        err = "?" if e["fingertip_err_mm"] is None else f"{e['fingertip_err_mm']:.1f}"
        print(f"[{e['hand']}] shipped {e['file']} ({e['bytes'] / 2**20:.1f} MiB, {e['samples']} labels, "
              f"fingertip error {err} mm, inputs {e['inputs_sha256'][:12]})", flush=True)
    return entries


def train_nets(args: RetargetSettings) -> list[dict]:
    """Train (or with ``publish``, ship) the nets of ``args.hand``; returns a training card or manifest entry each."""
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
