"""Retargeting data: human poses sampled in the eigengrasp box, labelled by the optimizer.

As CrossDex: ``w ~ U[min, max]`` of the GRAB eigengrasps with ``k`` components,
``pose45 = reconstruct(w)``, each pose labelled independently with
:class:`~crossdex.retarget.optimizer.RetargetOptimizer` (CrossDex labelled interpolated random
walks sequentially; independent labels make the target a function of the pose alone).
Labelled sets are cached as ``cache_dir("retarget", hand)/data-k<k>-<objective>-n<N>-s<seed>.pt``
(a dict of tensors, loadable with ``weights_only=True``) that records the fingerprint of what the labels were
built from (``inputs_sha256``, :mod:`crossdex.retarget.inputs`) and the optimizer settings; a set recording other
(or no) inputs or settings is relabelled.
"""

from __future__ import annotations

import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import torch

from crossdex.errors import ConfigError
from crossdex.hands import load_hand
from crossdex.human import GRAB_KS, load_grab_eigengrasp
from crossdex.paths import cache_dir
from crossdex.retarget.inputs import inputs_fingerprint, net_inputs
from crossdex.retarget.objectives import OBJECTIVES, make_objective
from crossdex.retarget.optimizer import OptimizerCfg, RetargetOptimizer


def check_k(k: int) -> int:
    """``k`` must name a GRAB eigengrasp file (1, 3, 9, 18, 36, 45)."""
    if isinstance(k, bool) or k not in GRAB_KS:
        raise ConfigError(f"eigengrasp k={k!r} out of range; valid: {', '.join(map(str, GRAB_KS))}")
    return int(k)


def sample_poses(n: int, k: int = 9, seed: int = 0) -> torch.Tensor:
    """``(n, 45)`` float32 human finger poses, uniform in the box of the k-component GRAB eigengrasps."""
    basis = load_grab_eigengrasp(check_k(k))
    g = torch.Generator().manual_seed(seed)
    return basis.reconstruct(basis.sample_uniform(int(n), generator=g))


@dataclass
class RetargetData:
    """Human poses (N, 45) and optimizer labels (N, n_dof: all hand joints, registry order)."""

    hand: str
    k: int
    objective: str
    seed: int
    pose45: torch.Tensor
    q: torch.Tensor
    cost: torch.Tensor
    label_seconds: float
    optimizer: str = ""  # repr of the OptimizerCfg that made the labels
    inputs_sha256: str = ""  # inputs_fingerprint(net_inputs(hand, k, objective)) when labelled

    def to_dict(self) -> dict:
        return {"hand": self.hand, "k": self.k, "objective": self.objective, "seed": self.seed,
                "pose45": self.pose45, "q": self.q, "cost": self.cost,
                "label_seconds": float(self.label_seconds), "optimizer": self.optimizer,
                "inputs_sha256": self.inputs_sha256}

    @classmethod
    def from_dict(cls, d: dict) -> RetargetData:
        return cls(d["hand"], int(d["k"]), d["objective"], int(d["seed"]), d["pose45"], d["q"], d["cost"],
                   float(d["label_seconds"]), str(d.get("optimizer", "")), str(d.get("inputs_sha256", "")))


def _label_worker(args) -> tuple[torch.Tensor, torch.Tensor]:
    hand, objective, cfg, pose45, threads = args
    torch.set_num_threads(threads)
    res = RetargetOptimizer(hand, objective, cfg).retarget(pose45.to(torch.float64))
    return res.q_full.to(torch.float32), res.cost.to(torch.float32)


def label_poses(hand: str, pose45: torch.Tensor, objective: str = "dexpilot", cfg: OptimizerCfg | None = None,
                workers: int = 1, block: int = 2000,
                progress: Callable[[int, int, float], None] | None = None) -> tuple[torch.Tensor, torch.Tensor]:
    """Optimizer labels ``(N, n_dof)`` float32 and costs ``(N,)`` for poses ``(N, 45)``.

    ``workers > 1`` labels blocks of ``block`` poses in that many processes (one thread each).
    ``progress(done, total, seconds)`` is called after each block.
    """
    load_hand(hand)
    make_objective(objective, len(load_hand(hand).fingertip_links))
    cfg = cfg or OptimizerCfg()
    n = pose45.shape[0]
    blocks = [pose45[i : i + block] for i in range(0, n, block)]
    qs, cs, done, t0 = [], [], 0, time.perf_counter()
    if workers <= 1:
        opt = RetargetOptimizer(hand, objective, cfg)
        for b in blocks:
            res = opt.retarget(b.to(torch.float64))
            qs.append(res.q_full.to(torch.float32)), cs.append(res.cost.to(torch.float32))
            done += b.shape[0]
            if progress:
                progress(done, n, time.perf_counter() - t0)
    else:
        import multiprocessing as mp

        with ProcessPoolExecutor(workers, mp_context=mp.get_context("fork")) as ex:
            for b, (q, c) in zip(blocks, ex.map(_label_worker, [(hand, objective, cfg, b, 1) for b in blocks])):
                qs.append(q), cs.append(c)
                done += b.shape[0]
                if progress:
                    progress(done, n, time.perf_counter() - t0)
    return torch.cat(qs), torch.cat(cs)


def data_path(hand: str, k: int, objective: str, samples: int, seed: int) -> Path:
    return cache_dir("retarget", hand) / f"data-k{k}-{objective}-n{samples}-s{seed}.pt"


def build_dataset(hand: str, k: int = 9, objective: str = "dexpilot", samples: int = 50000, seed: int = 0,
                  cfg: OptimizerCfg | None = None, workers: int = 1, use_cache: bool = True,
                  progress: Callable[[int, int, float], None] | None = None) -> RetargetData:
    """Sample and label ``samples`` poses, or read them from the cache if they were labelled from the current
    inputs (:func:`~crossdex.retarget.inputs.net_inputs`) with the same optimizer settings."""
    load_hand(hand)
    check_k(k)
    if objective not in OBJECTIVES:
        make_objective(objective, 5)  # raises UnknownNameError
    cfg = cfg or OptimizerCfg()
    fingerprint = inputs_fingerprint(net_inputs(hand, k, objective))  # read before labelling
    path = data_path(hand, k, objective, samples, seed)
    if use_cache and path.is_file():
        try:
            data = RetargetData.from_dict(torch.load(path, weights_only=True))
            if data.optimizer == repr(cfg) and data.inputs_sha256 == fingerprint:
                return data
        except Exception:  # a broken cache file is rebuilt
            pass
        path.unlink(missing_ok=True)  # stale (other inputs or optimizer settings) or broken
    pose45 = sample_poses(samples, k, seed)
    t0 = time.perf_counter()
    q, cost = label_poses(hand, pose45, objective, cfg, workers=workers, progress=progress)
    data = RetargetData(hand, k, objective, seed, pose45, q, cost, time.perf_counter() - t0, repr(cfg), fingerprint)
    if use_cache:
        torch.save(data.to_dict(), path)
    return data
