"""DAgger: the student acts in the env, every env's own teacher labels the action, behaviour cloning with MSE.

Per iteration: ``num_steps_per_env`` rollout steps (the student's deterministic actions drive the envs, except a
fraction ``beta_t = max(0, 1 - it / teacher_mix_iterations)`` of envs that follow their teacher while mixing is on),
then ``num_learning_epochs`` passes of shuffled mini-batches over the (student observation, teacher action) pairs.
Checkpoints are written atomically and training resumes from them.
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import torch
from torch.utils.tensorboard import SummaryWriter

from crossdex.config import check_choice, from_dict, read_yaml
from crossdex.envs import GraspEnv
from crossdex.errors import ConfigError
from crossdex.paths import CFG_DIR
from crossdex.rl.checkpoint import atomic_save, checkpoint_run_id, load_checkpoint, new_run_id
from crossdex.rl.experts import ExpertSet
from crossdex.rl.env_settings import env_infos
from crossdex.rl.runner import would_exceed
from crossdex.rl.student import StudentCfg, StudentPolicy, build_student


MATMUL_PRECISIONS = ("highest", "high", "medium")


def behaviour_cloning_step(student: torch.nn.Module, optimizer: torch.optim.Optimizer, inputs: torch.Tensor,
                           labels: torch.Tensor, max_grad_norm: float) -> torch.Tensor:
    """One minibatch of DAgger's update: MSE to the teachers' actions, backward, gradient clipping, optimizer step;
    returns the loss (detached, on the device)."""
    loss = torch.nn.functional.mse_loss(student(inputs), labels)
    optimizer.zero_grad(set_to_none=True)
    loss.backward()
    torch.nn.utils.clip_grad_norm_(student.parameters(), max_grad_norm)
    optimizer.step()
    return loss.detach()


@dataclass(frozen=True)
class DaggerCfg:
    num_steps_per_env: int = 8
    num_learning_epochs: int = 5
    minibatch_size: int = 4096
    learning_rate: float = 3e-4
    max_grad_norm: float = 1.0
    teacher_mix_iterations: int = 0
    save_interval: int = 50
    matmul_precision: str = "highest"  # torch.set_float32_matmul_precision, process-wide (high: TF32 on CUDA)
    student: StudentCfg = field(default_factory=StudentCfg)

    def __post_init__(self) -> None:
        check_choice("matmul_precision", self.matmul_precision, MATMUL_PRECISIONS)


def load_dagger_cfg(**overrides: object) -> DaggerCfg:
    data = read_yaml(CFG_DIR / "distill.yaml")
    data.update(overrides)
    return from_dict(DaggerCfg, data, where="cfg/distill.yaml")


class DaggerTrainer:
    """Distils ``experts`` into a :class:`StudentPolicy` on ``env`` (which must compute the ``student`` group)."""

    def __init__(self, env: GraspEnv, experts: ExpertSet, cfg: DaggerCfg, log_dir: Path | None, device: str):
        if "student" not in env.get_observations().keys():
            raise ConfigError("distillation needs the env's student observation: build it with student_obs=True")
        self.env, self.experts, self.cfg, self.device = env, experts, cfg, torch.device(device)
        torch.set_float32_matmul_precision(cfg.matmul_precision)
        obs = env.get_observations()
        self.student = StudentPolicy(obs["student"].shape[-1], env.num_actions, env.student_cloud_slice,
                                     cfg.student).to(self.device)
        self.optimizer = torch.optim.Adam(self.student.parameters(), lr=cfg.learning_rate)
        self.iteration = 0  # the next iteration to run
        self.run_id = new_run_id()  # kept by the checkpoints; a resume takes the checkpoint's
        self.log_dir = log_dir
        self.writer = SummaryWriter(str(log_dir)) if log_dir is not None else None
        self.gen = torch.Generator(device=env.device).manual_seed(env.cfg.seed + 1)

    # ------------------------------------------------------------------------------------------ checkpoints
    def save(self, path: Path) -> Path:
        return atomic_save({"student_state_dict": self.student.state_dict(),
                            "optimizer_state_dict": self.optimizer.state_dict(), "iter": self.iteration - 1,
                            "infos": {"env": env_infos(self.env), "student": self.student.spec(),
                                      "experts": {o: str(p) for o, p in self.experts.paths.items()},
                                      "dagger": asdict(self.cfg), "run_id": self.run_id}}, path)

    def load(self, path: Path) -> None:
        ckpt = load_checkpoint(path, map_location=str(self.device))
        if "student_state_dict" not in ckpt:
            raise ConfigError(f"{path} is not a student checkpoint (no student_state_dict)")
        self.student.load_state_dict(ckpt["student_state_dict"])
        self.optimizer.load_state_dict(ckpt["optimizer_state_dict"])
        self.iteration = int(ckpt["iter"]) + 1
        self.run_id = checkpoint_run_id(ckpt) or self.run_id

    # ------------------------------------------------------------------------------------------ training
    def _mix(self) -> float:
        n = self.cfg.teacher_mix_iterations
        return max(0.0, 1.0 - self.iteration / n) if n > 0 else 0.0

    def _rollout(self) -> tuple[torch.Tensor, torch.Tensor, dict[str, float]]:
        env, obs = self.env, self.env.get_observations()
        inputs, labels = [], []
        stats = {"reward": 0.0, "done": 0.0, "success": 0.0}
        beta = self._mix()
        self.student.eval()
        with torch.no_grad():
            for _ in range(self.cfg.num_steps_per_env):
                x = obs["student"].to(self.device)
                label = self.experts.actions(obs, env.object_index).to(self.device)
                action = self.student(x)
                if beta > 0:
                    use_teacher = torch.rand(env.num_envs, 1, device=env.device, generator=self.gen) < beta
                    action = torch.where(use_teacher.to(self.device), label, action)
                inputs.append(x)
                labels.append(label)
                obs, reward, done, extras = env.step(action.to(env.device))
                stats["reward"] += float(reward.mean()) / self.cfg.num_steps_per_env
                stats["done"] += float(done.sum())
                stats["success"] += float(extras["success"].sum())
        stats["success_rate"] = stats["success"] / max(stats["done"], 1.0)
        stats["beta"] = beta
        return torch.cat(inputs), torch.cat(labels), stats

    def _update(self, inputs: torch.Tensor, labels: torch.Tensor) -> float:
        self.student.train()
        self.student.update_normalization(inputs)
        n, losses = inputs.shape[0], []
        batch = min(self.cfg.minibatch_size, n)
        for _ in range(self.cfg.num_learning_epochs):
            order = torch.randperm(n, device=self.device)
            for start in range(0, n - batch + 1, batch):
                ids = order[start:start + batch]
                loss = behaviour_cloning_step(self.student, self.optimizer, inputs[ids], labels[ids],
                                              self.cfg.max_grad_norm)
                losses.append(float(loss))
        return sum(losses) / len(losses)

    def learn(self, total_iterations: int, time_limit_s: float | None = None, run_dir: Path | None = None) -> int:
        """Run iterations ``self.iteration .. total_iterations - 1`` (or until the time limit); returns how many."""
        start, t0 = self.iteration, time.time()
        while self.iteration < total_iterations:
            if time_limit_s is not None and self.iteration > start and \
                    would_exceed(time.time() - t0, self.iteration - start, 1, time_limit_s):
                print(f"time limit {time_limit_s:.0f} s reached: stopping after iteration {self.iteration - 1}")
                break
            t_it = time.time()
            inputs, labels, stats = self._rollout()
            loss = self._update(inputs, labels)
            samples = inputs.shape[0]
            self._log(loss, stats, samples / (time.time() - t_it), total_iterations, t0, start)
            self.iteration += 1
            if run_dir is not None and (self.iteration % self.cfg.save_interval == 0
                                        or self.iteration == total_iterations):
                self.save(run_dir / f"student_{self.iteration - 1}.pt")
        if run_dir is not None and self.iteration > start:
            self.save(run_dir / f"student_{self.iteration - 1}.pt")
        return self.iteration - start

    def _log(self, loss: float, stats: dict[str, float], samples_per_s: float, total: int, t0: float,
             start: int) -> None:
        it = self.iteration
        done = it - start + 1
        eta = (time.time() - t0) / done * (total - it - 1)
        print(f"[distill] it {it + 1}/{total}  bc loss {loss:.5f}  reward {stats['reward']:.3f}  "
              f"success {stats['success_rate']:.3f} ({stats['done']:.0f} episodes)  {samples_per_s:,.0f} samples/s  "
              f"ETA {eta / 60:.1f} min", flush=True)
        if self.writer is not None:
            self.writer.add_scalar("Loss/behavior_cloning", loss, it)
            self.writer.add_scalar("Perf/samples_per_s", samples_per_s, it)
            for key in ("reward", "success_rate", "beta"):
                self.writer.add_scalar(f"Rollout/{key}", stats[key], it)

    def policy(self):
        """Deterministic student actions from an env observation (for evaluation)."""
        self.student.eval()
        return lambda obs: self.student(obs["student"].to(self.device))


def student_policy_from_checkpoint(ckpt: dict, device: str):
    """The student network of a student checkpoint and its deterministic policy over env observations."""
    student = build_student(ckpt["infos"]["student"]).to(device)
    student.load_state_dict(ckpt["student_state_dict"])
    student.eval()
    return lambda obs: student(obs["student"].to(device))
