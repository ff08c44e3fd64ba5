"""Multi-GPU scaling of teacher training: PPO samples/s at ``--envs`` envs per GPU on 1..N GPUs.

Each GPU count is one ``torchrun --nproc_per_node=<g>`` of this script (``--worker``): every rank builds the
teacher env and rsl-rl runner exactly as ``crossdex teacher`` does (no logs, no checkpoints), trains ``--warmup``
iterations (kernel JIT, CUDA graph capture), then times ``--iters`` iterations between two barriers. Weak
scaling: the per-rank batch (and so the mini-batch count) stays the same. One ``multigpu_bench`` JSON per count:
``efficiency`` = (samples/s per GPU) / (samples/s on 1 GPU).

    python tools/bench_multigpu.py --gpus 1,2,4,8 --envs 8192                      # one host, NCCL
    python tools/bench_multigpu.py --device cpu --envs 8 --gpus 1,2 --backend gloo --iters 2 --warmup 1 \\
        --out-dir /tmp/multigpu                                                     # smoke run on the CPU
"""

from __future__ import annotations

import argparse
import json
import os
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import torch

from crossdex.errors import ConfigError, CrossDexError, run_command
from crossdex.hands import resolve_hands
from crossdex.results import write_result
from crossdex.rl import distributed


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--gpus", default="1,2,4,8", help="process counts, comma-separated; must include 1")
    p.add_argument("--envs", type=int, default=8192, help="envs per GPU (per process)")
    p.add_argument("--hands", default="train")
    p.add_argument("--object", default="box")
    p.add_argument("--device", default="cuda" if torch.cuda.is_available() else "cpu", help="cuda or cpu")
    p.add_argument("--backend", default=None, choices=distributed.BACKENDS, help="default: nccl on CUDA, else gloo")
    p.add_argument("--iters", type=int, default=10, help="timed PPO iterations")
    p.add_argument("--warmup", type=int, default=3, help="untimed PPO iterations first")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--timeout", type=float, default=1800, help="seconds per GPU count")
    p.add_argument("--out-dir", type=Path, default=None, help="default: docs/results")
    p.add_argument("--worker", type=Path, default=None, help=argparse.SUPPRESS)  # a rank; rank 0 writes this JSON
    return p.parse_args(argv)


def gpu_counts(args: argparse.Namespace) -> list[int]:
    try:
        counts = sorted({int(x) for x in args.gpus.split(",") if x.strip()})
    except ValueError:
        raise ConfigError(f"--gpus {args.gpus!r} is not a comma-separated list of integers") from None
    if not counts or counts[0] != 1:
        raise ConfigError(f"--gpus {args.gpus!r} must include 1 (efficiency is relative to one GPU)")
    if torch.device(args.device).type == "cuda":
        visible = torch.cuda.device_count()
        if counts[-1] > visible:
            raise ConfigError(f"--gpus {args.gpus!r} asks for {counts[-1]} GPUs; {visible} visible")
    return counts


def sync(env, device: str) -> None:
    for g in env.groups:
        g.sim.synchronize()
    if torch.device(device).type == "cuda":
        torch.cuda.synchronize(torch.device(device))
    distributed.barrier()


def worker(args: argparse.Namespace) -> None:
    """One rank: the teacher's env and runner, warm-up, then ``--iters`` timed iterations."""
    from crossdex.bench.env_bench import random_net

    from crossdex.envs import GraspEnv, load_env_cfg
    from crossdex.rl.config import load_train_cfg
    from crossdex.rl.runner import CrossDexRunner

    info = distributed.dist_info()
    device = distributed.rank_device(args.device, info)
    backend = distributed.check_backend(args.backend or distributed.default_backend(device), device)
    seed = distributed.rank_seed(args.seed, info)
    torch.manual_seed(seed)
    distributed.init_distributed(device, backend)
    try:
        env = GraspEnv(load_env_cfg(num_envs=args.envs, hands=resolve_hands(args.hands), objects=[args.object],
                                    device=device, seed=seed, allow_standin_retarget=True))
        for i, r in enumerate(env.retargeters):  # the cost of a real retarget network where none is trained
            if type(r).__name__ == "StandInRetarget":
                env.retargeters[i] = random_net(env.groups[i].num_dof, env.device)
        train_cfg = load_train_cfg(args.envs)
        train_cfg["seed"] = seed
        runner = CrossDexRunner(env, train_cfg, log_dir=None, device=device)  # no writer: no logs, no checkpoints
        runner.learn(args.warmup, init_at_random_ep_len=True)
        sync(env, device)
        t0 = time.perf_counter()
        runner.learn(args.iters)
        sync(env, device)
        seconds = time.perf_counter() - t0
        mem = None
        if torch.device(device).type == "cuda":
            free, total = torch.cuda.mem_get_info(torch.device(device))
            mem = round((total - free) / 2**30, 3)
        weight_diff = distributed.max_rank_diff(runner.alg.get_policy().state_dict().values())
        if info.is_main:
            samples = info.world_size * args.envs * train_cfg["num_steps_per_env"] * args.iters
            out = {"world_size": info.world_size, "seconds": seconds, "samples": samples,
                   "num_steps_per_env": train_cfg["num_steps_per_env"],
                   "num_mini_batches": train_cfg["algorithm"]["num_mini_batches"], "gpu_mem_gib_rank0": mem,
                   "rank_weight_max_diff": weight_diff, "backend": backend if info.is_distributed else None,
                   "device": device}
            args.worker.write_text(json.dumps(out))
    finally:
        distributed.cleanup()


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def launch(args: argparse.Namespace, gpus: int, out: Path) -> float:
    """One ``torchrun`` of ``gpus`` ranks; returns its wall-clock seconds."""
    cmd = [sys.executable, "-m", "torch.distributed.run", f"--nproc_per_node={gpus}", "--master_addr=127.0.0.1",
           f"--master_port={free_port()}", str(Path(__file__).resolve()), "--worker", str(out),
           "--envs", str(args.envs), "--hands", args.hands, "--object", args.object, "--device", args.device,
           "--iters", str(args.iters), "--warmup", str(args.warmup), "--seed", str(args.seed)]
    if args.backend:
        cmd += ["--backend", args.backend]
    env = dict(os.environ)
    for name, value in (("NCCL_NVLS_ENABLE", "0"), ("TORCH_SYMM_MEM_DISABLE_MULTICAST", "1"),
                        ("NVSHMEM_DISABLE_NVLS", "1")):
        env.setdefault(name, value)  # NVLink multicast off (docs/multi-gpu.md)
    env.setdefault("OMP_NUM_THREADS", str(max(1, (os.cpu_count() or 1) // gpus)))
    print(f"{gpus} process(es): {' '.join(cmd)}", flush=True)
    t0 = time.time()
    try:
        proc = subprocess.run(cmd, env=env, timeout=args.timeout)
    except subprocess.TimeoutExpired:
        raise CrossDexError(f"{gpus} GPU(s): torchrun ran past --timeout {args.timeout:.0f} s") from None
    if proc.returncode != 0 or not out.is_file():
        raise CrossDexError(f"{gpus} GPU(s): torchrun exited with {proc.returncode} and no result in {out}")
    return time.time() - t0


def main(argv: list[str] | None = None) -> list[Path]:
    args = parse_args(argv)
    if args.worker is not None:
        worker(args)
        return []
    counts = gpu_counts(args)
    runs = {}
    with tempfile.TemporaryDirectory() as tmp:
        for g in counts:
            out = Path(tmp) / f"{g}.json"
            wall = launch(args, g, out)
            runs[g] = {**json.loads(out.read_text()), "wall_s": wall}
    base = runs[1]["samples"] / runs[1]["seconds"]
    paths = []
    for g, r in runs.items():
        sps = r["samples"] / r["seconds"]
        metrics = {"gpus": g, "envs_per_gpu": args.envs, "samples_per_s": round(sps, 1),
                   "efficiency": round(sps / g / base, 4), "samples_per_s_per_gpu": round(sps / g, 1),
                   "iter_s": round(r["seconds"] / args.iters, 4), "gpu_mem_gib_rank0": r["gpu_mem_gib_rank0"],
                   "rank_weight_max_diff": r["rank_weight_max_diff"]}
        config = {"object": args.object, "hands": resolve_hands(args.hands), "envs_per_gpu": args.envs,
                  "iters": args.iters, "warmup": args.warmup, "seed": args.seed, "backend": r["backend"],
                  "num_steps_per_env": r["num_steps_per_env"], "num_mini_batches_per_rank": r["num_mini_batches"],
                  "torch": torch.__version__, "nccl_nvls_enable": os.environ.get("NCCL_NVLS_ENABLE", "0"),
                  "omp_num_threads": os.environ.get("OMP_NUM_THREADS", str(max(1, (os.cpu_count() or 1) // g))),
                  "gpu_counts": counts}
        device = "cpu" if torch.device(args.device).type == "cpu" else "cuda:0"
        path = write_result("multigpu_bench", f"{g}gpu-{args.envs}envs", metrics, config, device=device,
                            wall_s=r["wall_s"], out_dir=args.out_dir)
        print(metrics, "->", path, flush=True)
        paths.append(path)
    return paths


if __name__ == "__main__":
    run_command(main)
