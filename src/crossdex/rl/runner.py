"""rsl-rl's OnPolicyRunner with atomic checkpoint writes, safe (weights-only) loads and multi-GPU on any backend."""

from __future__ import annotations

import time
from pathlib import Path

import torch
import torch.distributed as dist
from rsl_rl.runners import OnPolicyRunner
from rsl_rl.utils import LogWriter

from crossdex.envs.grasp_env import NUM_ARM
from crossdex.errors import ConfigError
from crossdex.rl import distributed
from crossdex.rl.checkpoint import (OPTIMIZER_KEYS, CheckpointError, atomic_save, checkpoint_run_id, load_checkpoint,
                                   new_run_id, prune_checkpoints)
from crossdex.rl.env_settings import check_label_width, env_infos


def training_seconds(time_limit_min: float | None, stop_at: float | None, now: float) -> float | None:
    """The training time left: ``time_limit_min`` minutes, cut to what is left until the Unix time ``stop_at``
    (None: no limit)."""
    limits = [60 * time_limit_min] if time_limit_min is not None else []
    if stop_at is not None:
        limits.append(max(0.0, stop_at - now))
    return min(limits) if limits else None


def would_exceed(elapsed_s: float, done: int, upcoming: int, limit_s: float) -> bool:
    """Whether ``upcoming`` more iterations, at the pace of the ``done`` so far, would end past ``limit_s``."""
    return elapsed_s + elapsed_s / done * upcoming > limit_s


class CrossDexRunner(OnPolicyRunner):
    """Under torchrun every rank trains (rsl-rl averages the gradients); only rank 0 logs and saves checkpoints."""

    def __init__(self, env, train_cfg: dict, log_dir: str | None = None, device: str = "cpu") -> None:
        self.saved_paths: list[str] = []  # checkpoints this process wrote
        self.iteration_times: list[tuple[float, float]] = []  # (collect, update) seconds per trained iteration
        train_cfg = dict(train_cfg)
        # After each save only the newest this many model_<iter>.pt of the run folder are kept (0: all).
        self.keep_checkpoints = int(train_cfg.pop("keep_checkpoints", 0) or 0)
        # Initial exploration std of the 6 arm actions alone (null: the actor's init_std for every action).
        arm_init_std = train_cfg.pop("arm_init_std", None)
        if train_cfg.pop("tf32", False) and str(device).startswith("cuda"):
            # TF32 tensor-core matmuls for the 1024-wide MLPs (PPO update, inference, retarget nets); CPU unaffected.
            torch.backends.cuda.matmul.allow_tf32 = True
            torch.backends.cudnn.allow_tf32 = True
        super().__init__(env, train_cfg, log_dir=log_dir, device=device)
        # Samples of every rank per iteration; a resumed run counts on from the checkpoint's total (which may
        # have been trained with another number of envs), see samples_done().
        world_size = distributed.dist_info().world_size
        self.samples_per_iteration = env.num_envs * int(self.cfg["num_steps_per_env"]) * world_size
        self._samples_base, self._iterations_base = 0, 0
        # The run's --env/--scene/--ppo overrides (train_teacher sets them), saved as infos.overrides so that an
        # evaluation of the checkpoint can name the training recipe (crossdex.reports.tables).
        self.run_overrides: dict = {}
        self.run_id = new_run_id()  # kept by the checkpoints; a resume takes the checkpoint's
        if arm_init_std is not None:
            self.set_arm_init_std(float(arm_init_std))

    def set_arm_init_std(self, std: float) -> None:
        """Start the arm actions' exploration noise at ``std`` (a checkpoint loaded later overrides it)."""
        dist_module = getattr(self.alg.actor, "distribution", None)
        if std <= 0 or dist_module is None or not hasattr(dist_module, "std_param"):
            raise ConfigError(f"arm_init_std {std}: needs a value > 0 and a Gaussian actor with std_type 'scalar'")
        with torch.no_grad():
            dist_module.std_param[:NUM_ARM] = std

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
        saved["infos"] = {"env": env_infos(self.env), "samples": self.samples_done(self.current_learning_iteration + 1),
                          "overrides": self.run_overrides, "run_id": self.run_id, **(infos or {})}
        atomic_save(saved, path)
        self.saved_paths.append(str(path))
        self.logger.save_model(path, self.current_learning_iteration)
        if self.keep_checkpoints > 0:
            prune_checkpoints(Path(path).parent, self.keep_checkpoints)

    def learn(self, num_learning_iterations: int, init_at_random_ep_len: bool = False) -> None:
        """rsl-rl's ``learn``, but a log writer opened by an earlier call is kept, so a run trained in chunks
        (:meth:`learn_until`) writes one tensorboard file (rsl-rl opens a new writer per call and never closes
        tensorboard's). Writers of logging services (rsl-rl's LogWriter) are stopped after each call, so they are
        opened anew."""
        if self.logger.writer is not None and not isinstance(self.logger.writer, LogWriter):
            self.logger.init_logging_writer = lambda: None  # instance attribute: shadows the method for this call
        try:
            super().learn(num_learning_iterations, init_at_random_ep_len)
        finally:
            self.logger.__dict__.pop("init_logging_writer", None)

    def close_log_writer(self) -> None:
        """Flush and close the tensorboard writer (the next :meth:`learn` opens a new one)."""
        writer, self.logger.writer = self.logger.writer, None
        if writer is not None and not isinstance(writer, LogWriter):
            writer.close()

    def load(self, path: str, load_cfg: dict | None = None, strict: bool = True,
             map_location: str | None = None) -> dict | None:
        loaded = load_checkpoint(path, map_location=map_location)
        check_label_width((loaded.get("infos") or {}).get("env") or {}, path)
        wants_optimizer = load_cfg is None or load_cfg.get("optimizer")
        if wants_optimizer and not all(k in loaded for k in OPTIMIZER_KEYS):
            raise CheckpointError(f"checkpoint {path} has no optimizer state (a slim checkpoint): it can be "
                                  f"evaluated, distilled or finetuned from, not resumed")
        if self.alg.load(loaded, load_cfg, strict):
            # The saved iteration was completed: continue with the next one.
            self.current_learning_iteration = int(loaded["iter"]) + 1
            infos = loaded.get("infos") or {}
            self._iterations_base = self.current_learning_iteration
            # checkpoints written before samples were recorded: assume they ran with this run's envs
            self._samples_base = int(infos.get("samples", self._iterations_base * self.samples_per_iteration))
            self.run_id = checkpoint_run_id(loaded) or self.run_id
        return loaded.get("infos")

    def throughput(self) -> dict[str, float] | None:
        """Median seconds per iteration spent collecting (env steps and policy inference) and updating, and the
        samples per second of all ranks that gives, over the iterations :meth:`learn_until` ran (the first two,
        compilation and warm-up, left out where there are more); None before any."""
        times = self.iteration_times[2:] if len(self.iteration_times) > 4 else self.iteration_times
        if not times:
            return None
        collect = sorted(c for c, _ in times)[len(times) // 2]
        learn = sorted(u for _, u in times)[len(times) // 2]
        return {"iterations_timed": len(times), "collect_s_per_iteration": round(collect, 4),
                "update_s_per_iteration": round(learn, 4),
                "samples_per_s": round(self.samples_per_iteration / (collect + learn), 1)}

    def samples_done(self, completed_iterations: int) -> int:
        """Environment samples (all ranks) collected by the end of ``completed_iterations`` iterations, counting
        the resumed checkpoint's own total."""
        return self._samples_base + (completed_iterations - self._iterations_base) * self.samples_per_iteration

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
        # Every chunk ends with a checkpoint: rsl-rl's own every-save_interval one would only duplicate it.
        interval, self.cfg["save_interval"] = self.cfg["save_interval"], 1 << 62
        log = self.logger.log

        def log_whole_run(*, it: int, start_it: int, total_it: int, **kwargs) -> None:
            """rsl-rl's progress block counts iterations and the ETA over the whole run, not over one chunk."""
            last = total_iterations
            if time_limit_s is not None:  # the iteration the time limit ends on, at the pace so far
                last = min(last, start + int(time_limit_s / max(time.time() - t0, 1e-9) * (it + 1 - start)))
            if "collect_time" in kwargs and "learn_time" in kwargs:
                self.iteration_times.append((float(kwargs["collect_time"]), float(kwargs["learn_time"])))
            log(it=it, start_it=start, total_it=max(last, it + 1), **kwargs)

        self.logger.log = log_whole_run
        try:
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
        finally:
            self.cfg["save_interval"] = interval
            self.logger.__dict__.pop("log", None)
            self.close_log_writer()
        self.current_learning_iteration = nxt - 1  # also when nothing was left to train (a resumed, finished run)
        return nxt - start
