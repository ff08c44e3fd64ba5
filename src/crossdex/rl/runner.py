"""rsl-rl's OnPolicyRunner with atomic checkpoint writes, safe (weights-only) loads and multi-GPU on any backend."""

from __future__ import annotations

import dataclasses
import time
from typing import Any

import torch
import torch.distributed as dist
from rsl_rl.runners import OnPolicyRunner

from crossdex.errors import ConfigError
from crossdex.rl import distributed
from crossdex.rl.checkpoint import atomic_save, load_checkpoint


# Env settings that belong to one run, not to the trained policy: an evaluation chooses its own.
RUN_ENV_KEYS = ("num_envs", "hands", "objects", "device", "seed", "success_steps", "allow_standin_retarget",
                "student_obs")


def plain_settings(cfg: Any) -> dict:
    """A settings dataclass as nested dicts, lists and scalars (what ``torch.load(weights_only=True)`` reads)."""
    def plain(value: Any) -> Any:
        if isinstance(value, dict):
            return {k: plain(v) for k, v in value.items()}
        if isinstance(value, (list, tuple)):
            return [plain(v) for v in value]
        return value
    return plain(dataclasses.asdict(cfg))


def env_infos(env) -> dict:
    """What a checkpoint must remember to rebuild its env: object, hands, action space (plain types only), plus
    every other env and scene setting it was trained with (``env_cfg``, ``scene_cfg``: ``--env``/``--scene``
    overrides included), so evaluations and DAgger experts run in the same physics and reward."""
    cfg = env.cfg
    env_cfg = {k: v for k, v in plain_settings(cfg).items() if k not in RUN_ENV_KEYS}
    return {"objects": list(cfg.objects), "hands": list(cfg.hands), "action_mode": cfg.action_mode,
            "num_eigengrasps": cfg.num_eigengrasps, "retarget_objective": cfg.retarget_objective,
            "obs_hand_dof": cfg.obs_hand_dof, "obs_embodiment_label": cfg.obs_embodiment_label,
            "obs_mount_offset": cfg.obs_mount_offset, "env_cfg": env_cfg, "scene_cfg": plain_settings(env.scene)}


def saved_env_settings(saved: dict) -> tuple[dict, dict]:
    """``(env settings, scene settings)`` to rebuild the env of a checkpoint's ``infos.env`` for a new run (other
    hands, objects, envs): everything it was trained with where the checkpoint has it, else (older checkpoints) its
    action space and observation flags, with the scene at its defaults."""
    env_cfg = saved.get("env_cfg")
    if env_cfg is None:
        env_cfg = {k: v for k, v in saved.items() if k not in ("objects", "hands")}
    return dict(env_cfg), dict(saved.get("scene_cfg") or {})


def settings_difference(a: tuple[dict, dict], b: tuple[dict, dict]) -> tuple[str, object, object] | None:
    """The first ``(key, value in a, value in b)`` where two ``(env, scene)`` settings pairs differ (keys read
    ``env.<name>``, ``env.reward.<name>``, ``scene.<name>``), or None if they agree. Only keys both have are
    compared: a setting added to the code after a checkpoint was written is not a difference."""
    def flatten(prefix: str, d: dict) -> dict:
        out = {}
        for k, v in d.items():
            out.update(flatten(f"{prefix}{k}.", v) if isinstance(v, dict) else {f"{prefix}{k}": v})
        return out

    flat_a, flat_b = ({**flatten("env.", env), **flatten("scene.", scene)} for env, scene in (a, b))
    key = next((k for k in sorted(flat_a.keys() & flat_b.keys()) if flat_a[k] != flat_b[k]), None)
    return None if key is None else (key, flat_a[key], flat_b[key])


def would_exceed(elapsed_s: float, done: int, upcoming: int, limit_s: float) -> bool:
    """Whether ``upcoming`` more iterations, at the pace of the ``done`` so far, would end past ``limit_s``."""
    return elapsed_s + elapsed_s / done * upcoming > limit_s


class CrossDexRunner(OnPolicyRunner):
    """Under torchrun every rank trains (rsl-rl averages the gradients); only rank 0 logs and saves checkpoints."""

    def __init__(self, env, train_cfg: dict, log_dir: str | None = None, device: str = "cpu") -> None:
        self.saved_paths: list[str] = []  # checkpoints this process wrote
        train_cfg = dict(train_cfg)
        if train_cfg.pop("tf32", False) and str(device).startswith("cuda"):
            # TF32 tensor-core matmuls for the 1024-wide MLPs (PPO update, inference, retarget nets); CPU unaffected.
            torch.backends.cuda.matmul.allow_tf32 = True
            torch.backends.cudnn.allow_tf32 = True
        super().__init__(env, train_cfg, log_dir=log_dir, device=device)

    def _configure_multi_gpu(self) -> None:
        """rsl-rl's multi-GPU set-up without its hard-coded NCCL: the process group is joined (or found) through
        :func:`crossdex.rl.distributed.init_distributed`, so gloo on the CPU works as well as NCCL on GPUs."""
        info = distributed.dist_info()
        if not info.is_distributed:
            super()._configure_multi_gpu()
            return
        expected = distributed.rank_device(str(self.device), info)
        if str(self.device) != expected:
            raise ConfigError(f"device {self.device!r} of rank {info.rank} must be {expected!r} (LOCAL_RANK="
                              f"{info.local_rank}); pass crossdex.rl.distributed.rank_device(device)")
        distributed.init_distributed(str(self.device))
        if dist.get_world_size() != info.world_size or dist.get_rank() != info.rank:
            raise ConfigError(f"process group (rank {dist.get_rank()} of {dist.get_world_size()}) does not match "
                              f"RANK={info.rank} WORLD_SIZE={info.world_size}")
        self.gpu_world_size, self.gpu_global_rank, self.gpu_local_rank = info.world_size, info.rank, info.local_rank
        self.is_distributed = True
        self.cfg["multi_gpu"] = {"global_rank": info.rank, "local_rank": info.local_rank,
                                 "world_size": info.world_size}

    def save(self, path: str, infos: dict | None = None) -> None:
        saved = self.alg.save()
        saved["iter"] = self.current_learning_iteration
        saved["infos"] = {"env": env_infos(self.env), **(infos or {})}
        atomic_save(saved, path)
        self.saved_paths.append(str(path))
        self.logger.save_model(path, self.current_learning_iteration)

    def load(self, path: str, load_cfg: dict | None = None, strict: bool = True,
             map_location: str | None = None) -> dict | None:
        loaded = load_checkpoint(path, map_location=map_location)
        if self.alg.load(loaded, load_cfg, strict):
            # The saved iteration was completed: continue with the next one.
            self.current_learning_iteration = int(loaded["iter"]) + 1
        return loaded.get("infos")

    def learn_until(self, total_iterations: int, time_limit_s: float | None = None, chunk: int = 50,
                    init_at_random_ep_len: bool = True) -> int:
        """Train iterations ``current .. total_iterations - 1``, or fewer if ``time_limit_s`` would be exceeded.

        Runs rsl-rl's ``learn`` in chunks of ``chunk`` iterations (each ends with a checkpoint) and does not start
        a chunk that would not finish in time at the pace so far. Afterwards ``current_learning_iteration`` is the
        last completed iteration, as after ``learn``. Returns the number of iterations trained. Under torchrun
        rank 0's clock decides for every rank, so all of them run the same chunks.
        """
        start = nxt = self.current_learning_iteration
        t0 = time.time()
        while nxt < total_iterations:
            n = min(chunk, total_iterations - nxt)
            if time_limit_s is not None and nxt > start:
                if distributed.broadcast_object(would_exceed(time.time() - t0, nxt - start, n, time_limit_s)):
                    if distributed.is_main_process():
                        print(f"time limit {time_limit_s:.0f} s reached: stopping after iteration {nxt - 1}")
                    break
            self.current_learning_iteration = nxt  # learn() starts here and ends on its last iteration
            self.learn(num_learning_iterations=n, init_at_random_ep_len=init_at_random_ep_len and nxt == start)
            nxt = self.current_learning_iteration + 1
        if nxt > start:
            self.current_learning_iteration = nxt - 1
        return nxt - start
