"""Retargeting benchmark: optimizer throughput (CPU), network throughput, network vs optimizer error.

Usage: ``python tools/bench_retarget.py [--hand all] [--poses 1000] [--batches 8192 65536] [--device cpu]``

Per hand, on ``--poses`` fresh eigengrasp samples (seed 12345, not used for training):

* ``optimizer_poses_per_s``: :class:`RetargetOptimizer` (defaults: OSQP, 2 starts) with
  ``--threads`` torch threads (default 1), always on the CPU;
* ``net_poses_per_s`` at each batch size on ``--device`` (inference mode, synchronised, best of
  ``--repeats``; ``--net-threads`` torch threads on the CPU); ``batch`` / ``net_poses_per_s`` report
  the largest batch, all sizes are in ``net_poses_per_s_by_batch``;
* ``fingertip_err_mm`` (mean over poses of the mean fingertip distance) and ``joint_mse_rad2`` of the
  trained network against the optimizer on the same poses (held out).

Writes ``docs/results/retarget_bench-<hand>-<date>.json`` (fields: ../shared/docs/results.md). A hand
without a trained network is timed with an untrained one of the same shape (``net_trained``: false,
error fields null).
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

import torch

from crossdex.errors import CrossDexError, run_command
from crossdex.hands import load_hand, resolve_hands
from crossdex.results import write_result
from crossdex.retarget.dataset import sample_poses
from crossdex.retarget.network import RetargetNet, fingertip_error_mm, load_retarget_net, net_paths
from crossdex.retarget.optimizer import OptimizerCfg, RetargetOptimizer


def _sync(device: torch.device) -> None:
    if device.type == "cuda":
        torch.cuda.synchronize(device)


PRECISIONS = ("fp32", "tf32", "bf16")


def net_throughput(net: torch.nn.Module, batch: int, device: torch.device, repeats: int,
                   precision: str = "fp32") -> float:
    """Poses/s of one batched forward pass (best of ``repeats``); tf32 / bf16 only change CUDA matmuls."""
    x = torch.randn(batch, 45, device=device) * 0.5
    best = float("inf")
    torch.backends.cuda.matmul.allow_tf32 = precision == "tf32"
    autocast = torch.autocast(device.type, dtype=torch.bfloat16, enabled=precision == "bf16")
    with torch.inference_mode(), autocast:
        net(x)
        _sync(device)
        for _ in range(repeats):
            t = time.perf_counter()
            net(x)
            _sync(device)
            best = min(best, time.perf_counter() - t)
    return batch / best


def bench_hand(hand: str, args: argparse.Namespace) -> tuple[dict, dict, float]:
    t0 = time.perf_counter()
    device = torch.device(args.device)
    poses = sample_poses(args.poses, args.k, seed=12345)
    cfg = OptimizerCfg(solver=args.solver)
    res = opt_s = None
    if not args.net_only:
        opt = RetargetOptimizer(hand, args.objective, cfg)
        opt.retarget(sample_poses(16, args.k, seed=1).to(torch.float64))  # warm-up (imports, caches)
        t = time.perf_counter()
        res = opt.retarget(poses.to(torch.float64))
        opt_s = time.perf_counter() - t
    trained = True
    try:
        net = load_retarget_net(hand, args.k, args.objective, device=device)
    except CrossDexError:
        trained = False
        net = RetargetNet(load_hand(hand).num_dof).to(device).eval()
    opt_threads = torch.get_num_threads()
    torch.set_num_threads(args.net_threads)
    by_precision = {p: {str(b): round(net_throughput(net, b, device, args.repeats, p), 1) for b in args.batches}
                    for p in args.precisions}
    by_batch = by_precision[args.precisions[0]]
    torch.set_num_threads(opt_threads)
    err = mse = None
    if trained and res is not None:
        with torch.inference_mode():
            q_net = net(poses.to(device)).float().cpu()
        q_opt = res.q_full.to(torch.float32)
        err = float(fingertip_error_mm(hand, q_net, q_opt).mean())
        mse = float(((q_net - q_opt) ** 2).mean())
    big = str(max(args.batches))
    metrics = {
        "hand": hand,
        "batch": int(big),
        "net_poses_per_s": by_batch[big],
        "optimizer_poses_per_s": None if opt_s is None else round(args.poses / opt_s, 1),
        "fingertip_err_mm": None if err is None else round(err, 3),
        "joint_mse_rad2": None if mse is None else round(mse, 5),
        "net_poses_per_s_by_batch": by_batch,
        "net_poses_per_s_by_precision": by_precision,
        "net_trained": trained,
        "optimizer_mean_cost": None if res is None else round(float(res.cost.mean()), 5),
        "optimizer_mean_iters": None if res is None else round(float(res.iters.float().mean()), 2),
        "osqp_failures": None if res is None else int(res.stats.get("osqp_failures", 0)),
    }
    config = {
        "k": args.k,
        "objective": args.objective,
        "optimizer_poses": 0 if args.net_only else args.poses,
        "net_only": args.net_only,
        "optimizer": repr(cfg),
        "optimizer_device": "cpu",
        "optimizer_torch_threads": torch.get_num_threads(),
        "net_torch_threads": args.net_threads,
        "batches": list(args.batches),
        "precisions": list(args.precisions),  # net_poses_per_s is the first
        "repeats": args.repeats,
        "net_file": str(net_paths(hand, args.k, args.objective)[0].name) if trained else None,
        "pose_seed": 12345,
    }
    return metrics, config, time.perf_counter() - t0


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--hand", default="all")
    p.add_argument("--k", type=int, default=9)
    p.add_argument("--objective", default="dexpilot")
    p.add_argument("--solver", default="osqp")
    p.add_argument("--poses", type=int, default=1000, help="poses for the optimizer timing and the error")
    p.add_argument("--batches", type=int, nargs="+", default=[8192, 65536])
    p.add_argument("--repeats", type=int, default=5)
    p.add_argument("--precisions", nargs="+", default=["fp32"], choices=PRECISIONS,
                   help="matmul precisions to time the network in (tf32 / bf16 matter on the GPU only)")
    p.add_argument("--device", default="cuda" if torch.cuda.is_available() else "cpu")
    p.add_argument("--threads", type=int, default=1, help="torch threads for the optimizer")
    p.add_argument("--net-threads", type=int, default=os.cpu_count() or 1, help="torch threads for the CPU net timing")
    p.add_argument("--net-only", action="store_true",
                   help="time the network only (no optimizer, no error: needs just torch, e.g. on a GPU node)")
    p.add_argument("--out-dir", type=Path, default=None, help="default docs/results")
    args = p.parse_args()
    torch.set_num_threads(args.threads)
    for hand in resolve_hands(args.hand):
        metrics, config, wall = bench_hand(hand, args)
        path = write_result("retarget_bench", hand, metrics, config, device=args.device, wall_s=wall,
                            out_dir=args.out_dir)
        print(f"{hand}: optimizer {metrics['optimizer_poses_per_s']} poses/s, "
              f"net {metrics['net_poses_per_s_by_precision']} "
              f"poses/s, fingertip err {metrics['fingertip_err_mm']} mm, "
              f"joint MSE {metrics['joint_mse_rad2']} -> {path}")


if __name__ == "__main__":
    run_command(main)
