"""Speed of the student network's DAgger update: behaviour-cloning steps (forward, backward, Adam) and inference, per
network layout and float32 matmul precision, on synthetic observations of the real size.

    python tools/bench_student.py [--device cuda:0] [--batch 4096] [--layouts per_point,pool_first]
                                  [--precisions highest,high]

Layouts: ``per_point`` (cfg/distill.yaml's default: the two fully connected layers on every point, then the max)
and ``pool_first`` (``student.pool_before_mlp``: the max after the convolutions). Precisions are
``torch.set_float32_matmul_precision`` values (``high``: TF32 matmuls on CUDA; no effect on the CPU). The estimate
``update_s_per_iteration`` is the time of one DAgger update of ``--envs`` x 8 samples with cfg/distill.yaml's epochs.
Writes ``docs/results/student_bench-<device>-<date>.json``.
"""

from __future__ import annotations

import argparse
import time
from dataclasses import replace
from pathlib import Path

import torch

from crossdex.errors import ConfigError, run_command
from crossdex.results import write_result
from crossdex.rl.dagger import MATMUL_PRECISIONS, behaviour_cloning_step, load_dagger_cfg
from crossdex.rl.student import StudentPolicy

LAYOUTS = {"per_point": False, "pool_first": True}  # name -> StudentCfg.pool_before_mlp


def _sync(device: torch.device) -> None:
    if device.type == "cuda":
        torch.cuda.synchronize(device)


def _timed(fn, steps: int, device: torch.device) -> float:
    """Seconds of ``steps`` calls of ``fn`` after one warm-up call."""
    fn()
    _sync(device)
    t = time.perf_counter()
    for _ in range(steps):
        fn()
    _sync(device)
    return time.perf_counter() - t


def measure(layout: str, precision: str, args: argparse.Namespace) -> dict:
    """Update and inference samples/s of one student network."""
    device = torch.device(args.device)
    torch.set_float32_matmul_precision(precision)
    dagger = load_dagger_cfg()
    cfg = replace(dagger.student, pool_before_mlp=LAYOUTS[layout])
    cloud = slice(args.proprio, args.proprio + 3 * args.points)
    net = StudentPolicy(args.proprio + 3 * args.points, args.actions, cloud, cfg).to(device)
    optimizer = torch.optim.Adam(net.parameters(), lr=dagger.learning_rate)
    gen = torch.Generator(device=device).manual_seed(0)
    obs = torch.randn(args.batch, args.proprio + 3 * args.points, device=device, generator=gen) * 0.1
    labels = torch.rand(args.batch, args.actions, device=device, generator=gen) * 2 - 1

    def update() -> None:
        behaviour_cloning_step(net, optimizer, obs, labels, dagger.max_grad_norm)

    def infer() -> None:
        with torch.no_grad():
            net(obs)

    update_rate = args.steps * args.batch / _timed(update, args.steps, device)
    infer_rate = args.steps * args.batch / _timed(infer, args.steps, device)
    per_iteration = args.envs * dagger.num_steps_per_env * dagger.num_learning_epochs / update_rate
    return {"layout": layout, "precision": precision, "update_samples_per_s": round(update_rate, 1),
            "inference_samples_per_s": round(infer_rate, 1), "update_s_per_iteration": round(per_iteration, 3),
            "parameters": sum(p.numel() for p in net.parameters())}


def _names(text: str, valid, what: str) -> list[str]:
    names = [n.strip() for n in text.split(",") if n.strip()]
    for n in names:
        if n not in valid:
            raise ConfigError(f"--{what} {n!r} is not one of {', '.join(valid)}")
    return names


def main(argv: list[str] | None = None) -> dict:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--device", default="cuda:0" if torch.cuda.is_available() else "cpu")
    p.add_argument("--batch", type=int, default=4096, help="samples per step (cfg/distill.yaml: minibatch 4096)")
    p.add_argument("--steps", type=int, default=5, help="timed steps per measurement, after one warm-up step")
    p.add_argument("--envs", type=int, default=8192, help="envs of the DAgger iteration that update_s_per_iteration "
                                                          "estimates")
    p.add_argument("--layouts", default="per_point,pool_first")
    p.add_argument("--precisions", default="highest,high")
    p.add_argument("--proprio", type=int, default=36, help="proprioception values (6 arm + 15 palm/tips + 15 action)")
    p.add_argument("--points", type=int, default=512)
    p.add_argument("--actions", type=int, default=15, help="6 arm + 9 eigengrasp coefficients")
    p.add_argument("--results-dir", type=Path, default=None)
    args = p.parse_args(argv)
    try:
        layouts = _names(args.layouts, LAYOUTS, "layouts")
        precisions = _names(args.precisions, MATMUL_PRECISIONS, "precisions")
    except ConfigError as exc:
        p.error(str(exc))
    t0 = time.time()
    rows = []
    for layout in layouts:
        for precision in precisions:
            rows.append(measure(layout, precision, args))
            print(rows[-1], flush=True)
    torch.set_float32_matmul_precision("highest")
    config = {k: v for k, v in vars(args).items() if k != "results_dir"}
    path = write_result("student_bench", torch.device(args.device).type, {"variants": rows, "batch": args.batch},
                        config, device=args.device, wall_s=time.time() - t0, out_dir=args.results_dir)
    print(f"result: {path}")
    return {"result_path": path, "variants": rows}


if __name__ == "__main__":
    run_command(main)
