"""Count the torch operations and the host syncs of one env step, outside the physics.

On the GPU every torch operation is a kernel launch from Python, and a host sync (``.item()``, ``if t.any()``,
``nonzero``, boolean-mask indexing) makes the CPU wait until the GPU queue has drained, so the launches of the ops
after it no longer overlap with the GPU's work. Both counts are the same on every device, so they can be measured
here on the CPU: the ops of ``GraspEnv.step`` (the physics is Warp, not torch, and is not counted) and each sync
with the line of crossdex code that caused it; ``kernel_ops`` leaves out the views (select, slice, expand, ...),
which launch nothing, and ``ops_by_function`` counts those per crossdex function. Episodes are
``--episode-length`` steps and start staggered, so resets happen in most steps, as they do at 8192 envs (some 27
per step with 300-step episodes). A ``step_ops`` JSON goes to docs/results/.

    python tools/count_step_ops.py --envs 16 --steps 20
"""

from __future__ import annotations

import argparse
import time
import traceback
from collections import Counter
from pathlib import Path

import torch
from torch.utils._python_dispatch import TorchDispatchMode

import crossdex
from crossdex.config import parse_overrides
from crossdex.envs import GraspEnv, load_env_cfg
from crossdex.errors import run_command
from crossdex.hands import resolve_hands
from crossdex.results import write_result

# aten ops that make the host wait for the GPU queue: a scalar or a data-dependent shape back on the host, the error
# check of the linear-algebra ops without ``_ex`` (their ``info`` is read on the host), and a tensor made from Python
# data (``lift_fresh`` of more than a scalar: a copy from pageable host memory waits for the stream)
SYNC_OPS = {"_local_scalar_dense", "is_nonzero", "item", "nonzero", "masked_select", "unique", "_unique2",
            "repeat_interleave", "linalg_solve", "linalg_inv", "linalg_cholesky", "cholesky", "lift_fresh"}
SRC = str(Path(crossdex.__file__).resolve().parents[1])  # the source tree that runs (sites are named within it)


def _is_sync(name: str, args) -> bool:
    if name == "lift_fresh":  # a 0-dim one is a Python scalar (t[i] = 0.0), which CUDA kernels take by value
        return args[0].dim() > 0
    if name in SYNC_OPS:
        return True
    if name in ("index", "index_put", "index_put_") and len(args) > 1:  # a boolean mask as an index
        return any(isinstance(i, torch.Tensor) and i.dtype == torch.bool for i in (args[1] or ()))
    return False


def _site(function: bool = False) -> str:
    """The innermost frame of crossdex code on the stack (file:line, or file:function)."""
    for frame in reversed(traceback.extract_stack()[:-2]):
        if frame.filename.startswith(SRC):
            return f"{Path(frame.filename).relative_to(SRC)}:{frame.name if function else frame.lineno}"
    return "?"


class OpCounter(TorchDispatchMode):
    """Counts aten ops and host syncs; ``Tensor.tolist`` (which reads the data without an aten op on the CPU) is
    counted as a sync too."""

    def __init__(self):
        super().__init__()
        self.ops, self.sync_sites, self.op_functions = Counter(), Counter(), Counter()
        self.kernel_ops = 0
        self._tolist = torch.Tensor.tolist

    def __enter__(self):
        counter, tolist = self, self._tolist

        def counted_tolist(t: torch.Tensor):
            counter.sync_sites[_site()] += 1
            return tolist(t)

        torch.Tensor.tolist = counted_tolist
        return super().__enter__()

    def __exit__(self, *exc):
        torch.Tensor.tolist = self._tolist
        return super().__exit__(*exc)

    def __torch_dispatch__(self, func, types, args=(), kwargs=None):
        name = func._schema.name.split("::")[-1]
        self.ops[name] += 1
        if not func.is_view:  # views (select, slice, expand, ...) launch no kernel
            self.kernel_ops += 1
            self.op_functions[_site(function=True)] += 1
        if _is_sync(name, args):
            self.sync_sites[_site()] += 1
        return func(*args, **(kwargs or {}))


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--envs", type=int, default=16)
    p.add_argument("--hands", default="train")
    p.add_argument("--object", default="025_mug")
    p.add_argument("--steps", type=int, default=20, help="counted steps (after 5 uncounted ones)")
    p.add_argument("--episode-length", type=int, default=16, help="short, so that resets are counted too")
    p.add_argument("--env", nargs="*", action="extend", default=[], metavar="KEY=VALUE", help="env config overrides")
    p.add_argument("--results-dir", default=None)
    args = p.parse_args()
    t0 = time.perf_counter()
    cfg = load_env_cfg(num_envs=args.envs, hands=resolve_hands(args.hands), objects=[args.object], device="cpu",
                       episode_length=args.episode_length, **parse_overrides(args.env, "--env"))
    env = GraspEnv(cfg)
    gen = torch.Generator().manual_seed(0)
    env.episode_length_buf.copy_(torch.randint(0, args.episode_length, (args.envs,), generator=gen))
    actions = torch.rand(5 + args.steps, args.envs, env.num_actions, generator=gen) * 2 - 1
    resets = 0
    with torch.inference_mode():
        for t in range(5):
            env.step(actions[t])
        counter = OpCounter()
        for t in range(5, 5 + args.steps):
            with counter:
                done = env.step(actions[t])[2]
            resets += int(done.sum())
    n = args.steps
    metrics = {"envs": args.envs, "hands": [h.name for h in env.hands], "object": args.object, "steps": n,
               "resets_per_step": round(resets / n, 2),
               "torch_ops_per_step": round(sum(counter.ops.values()) / n, 1),
               "kernel_ops_per_step": round(counter.kernel_ops / n, 1),
               "host_syncs_per_step": round(sum(counter.sync_sites.values()) / n, 2),
               "sync_sites": {k: round(v / n, 2) for k, v in counter.sync_sites.most_common()},
               "top_ops": {k: round(v / n, 1) for k, v in counter.ops.most_common(15)},
               "ops_by_function": {k: round(v / n, 1) for k, v in counter.op_functions.most_common(20)}}
    for k, v in metrics.items():
        print(f"{k}: {v}")
    path = write_result("step_ops", f"{args.envs}envs", metrics, {"env": vars(args)}, device="cpu",
                        wall_s=time.perf_counter() - t0, out_dir=Path(args.results_dir))
    print(f"result: {path}")


if __name__ == "__main__":
    run_command(main)
