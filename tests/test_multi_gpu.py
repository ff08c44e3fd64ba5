"""Multi-GPU training on the CPU: torchrun, 2 gloo ranks x 8 envs, 2 PPO iterations, then a resume by both ranks.

Each rank dumps its final state (``--dump-rank-state``); the ranks must end bit-identical although each collected
different experience (seed + rank), and only rank 0 may have written checkpoints, logs and the result JSON.
"""

from __future__ import annotations

import json
import os
import socket
import subprocess
import sys

import pytest
import torch

from crossdex.errors import ConfigError
from crossdex.paths import REPO_ROOT
from crossdex.rl import distributed
from crossdex.rl.checkpoint import load_checkpoint

ARGS = ["--object", "box", "--hands", "allegro,ability", "--envs", "8", "--device", "cpu", "--allow-standin-retarget",
        "--eval-episodes", "2", "--eval-envs", "2", "--eval-hands", "train", "--no-record", "--save-interval", "1",
        "--dist-backend", "gloo", "--env", "episode_length=40"]


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def torchrun(root, name: str, *extra: str) -> dict:
    """Two ranks of `crossdex teacher`; returns both ranks' dumps."""
    dump = root / name
    cmd = [sys.executable, "-m", "torch.distributed.run", "--nproc_per_node=2", "--master_addr=127.0.0.1",
           f"--master_port={free_port()}", "-m", "crossdex.cli", "teacher", *ARGS, "--run-dir", str(root / "run"),
           "--results-dir", str(root / "results"), "--dump-rank-state", str(dump), *extra]
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    proc = subprocess.run(cmd, cwd=REPO_ROOT, env=env, capture_output=True, text=True, timeout=900)
    assert proc.returncode == 0, f"torchrun failed ({proc.returncode}):\n{proc.stdout[-4000:]}\n{proc.stderr[-4000:]}"
    return {r: torch.load(dump / f"rank{r}.pt", weights_only=True) for r in (0, 1)}


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    root = tmp_path_factory.mktemp("multi_gpu")
    first = torchrun(root, "first", "--iters", "2", "--time-limit", "60")  # 2 chunks: rank 0 times both ranks
    results_after_first = sorted((root / "results").glob("*.json"))
    resumed = torchrun(root, "resumed", "--iters", "3", "--resume")
    return root, first, results_after_first, resumed


def tensors(state: dict) -> dict[str, torch.Tensor]:
    """Every tensor of actor, critic and optimizer state, flattened to dotted names."""
    out = {}
    for key in ("actor_state_dict", "critic_state_dict"):
        out.update({f"{key}.{k}": v for k, v in state[key].items()})
    for pid, st in state["optimizer_state_dict"]["state"].items():
        out.update({f"optimizer.{pid}.{k}": torch.as_tensor(v) for k, v in st.items()})
    return out


def assert_identical(a: dict, b: dict) -> None:
    ta, tb = tensors(a), tensors(b)
    assert ta.keys() == tb.keys() and len(ta) > 10
    differ = [k for k in ta if not torch.equal(ta[k], tb[k])]
    assert not differ, f"ranks diverged in {len(differ)} tensors, e.g. {differ[:3]}"


def test_ranks_end_with_identical_weights_from_different_experience(runs):
    root, first, _, _ = runs
    assert first[0]["world_size"] == first[1]["world_size"] == 2
    assert first[0]["iter"] == first[1]["iter"] == 1
    # seed + rank: the two ranks stepped different envs ...
    obs0, obs1 = first[0]["rollout_obs"], first[1]["rollout_obs"]
    assert obs0.keys() == obs1.keys() and any(not torch.equal(obs0[k], obs1[k]) for k in obs0)
    # ... and still hold the same policy, critic and Adam moments (averaged gradients, shared learning rate).
    assert_identical(first[0], first[1])
    # The final checkpoint is that state, and training moved it away from the first checkpoint.
    final, early = load_checkpoint(root / "run" / "model_1.pt"), load_checkpoint(root / "run" / "model_0.pt")
    actor = first[1]["actor_state_dict"]
    assert all(torch.equal(final["actor_state_dict"][k], v) for k, v in actor.items())
    assert any(not torch.equal(early["actor_state_dict"][k], v) for k, v in actor.items())


def test_only_rank_0_writes_checkpoints_logs_and_the_result(runs):
    root, first, results, resumed = runs
    run = root / "run"
    # (rsl-rl's learn() saves at every save_interval and once more at its end, so a path may repeat)
    assert sorted(set(first[0]["checkpoints"])) == [str(run / "model_0.pt"), str(run / "model_1.pt")]
    assert first[1]["checkpoints"] == [] and first[1]["result_path"] is None
    assert len(results) == 1 and first[0]["result_path"] == str(results[0])
    record = json.loads(results[0].read_text())
    m, cfg = record["metrics"], record["config"]
    assert m["iterations"] == 2 and m["samples"] == 2 * 8 * 8 * 2  # iterations x envs x steps x ranks
    assert m["rank_weight_max_diff"] == 0.0 and set(m["success"]) == {"allegro", "ability"}
    assert cfg["world_size"] == 2 and cfg["envs_per_rank"] == 8 and cfg["dist_backend"] == "gloo"
    # Tensorboard files (events.out.tfevents.<time>.<host>.<pid>.<n>) come from rank 0's processes only: rsl-rl
    # saves checkpoints only where it has a writer. No stray temporary checkpoint files either.
    writers = {int(p.name.split(".")[-2]) for p in run.glob("events.out.tfevents.*")}
    assert writers == {first[0]["pid"], resumed[0]["pid"]} and first[1]["pid"] not in writers
    assert not list(run.glob(".*.tmp*"))


def test_resume_loads_the_same_checkpoint_on_every_rank(runs):
    root, first, _, resumed = runs
    assert resumed[0]["iter"] == resumed[1]["iter"] == 2
    assert set(resumed[0]["checkpoints"]) == {str(root / "run" / "model_2.pt")} and resumed[1]["checkpoints"] == []
    # Both ranks continued Adam from the checkpoint (step 1 -> 2 epochs x mini-batches further), not from scratch.
    step = lambda s: max(float(v["step"]) for v in s["optimizer_state_dict"]["state"].values())  # noqa: E731
    assert step(resumed[1]) == step(resumed[0]) == 1.5 * step(first[0])
    assert_identical(resumed[0], resumed[1])


def test_rank_helpers(monkeypatch):
    for name in ("RANK", "LOCAL_RANK", "WORLD_SIZE"):
        monkeypatch.delenv(name, raising=False)
    alone = distributed.dist_info()
    assert not alone.is_distributed and alone.is_main
    assert distributed.rank_device("cuda:3", alone) == "cuda:3" and distributed.rank_device("cuda", alone) == "cuda:0"
    assert distributed.rank_seed(7, alone) == 7
    two = distributed.DistInfo(rank=1, local_rank=1, world_size=2)
    assert distributed.rank_device("cpu", two) == "cpu" and distributed.rank_seed(7, two) == 8
    assert distributed.default_backend("cpu") == "gloo" and distributed.default_backend("cuda:0") == "nccl"
    with pytest.raises(ConfigError, match="backend 'nccl' needs a CUDA device, got 'cpu'"):
        distributed.check_backend("nccl", "cpu")
    with pytest.raises(ConfigError, match="unknown torch.distributed backend 'mpi'; valid: nccl, gloo"):
        distributed.check_backend("mpi", "cpu")
    monkeypatch.setenv("WORLD_SIZE", "2")
    monkeypatch.setenv("RANK", "2")
    with pytest.raises(ConfigError, match=r"RANK=2 must be in 0..1"):
        distributed.dist_info()
    monkeypatch.setenv("RANK", "x")
    with pytest.raises(ConfigError, match="RANK='x' is not an integer"):
        distributed.dist_info()
    if not torch.cuda.is_available():
        with pytest.raises(ConfigError, match="LOCAL_RANK=1 needs GPU cuda:1, but only 0 visible"):
            distributed.rank_device("cuda", two)
