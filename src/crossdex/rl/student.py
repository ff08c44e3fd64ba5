"""The vision-based student: a simplified PointNet over the object point cloud plus an MLP policy head.

Input: the env's ``student`` observation, i.e. proprioception (arm joints, palm and fingertip positions, last
action, optional extras) with the object point cloud (``num_points x 3``, arm base frame) at
``GraspEnv.student_cloud_slice``. The backbone is two 1-D convolutions (shared per-point MLP) and two fully
connected layers, max-pooled over the points (``pool_before_mlp``: the fully connected layers on the pooled feature,
PointNet's own order, about 13x fewer multiply-adds per point); its feature joins the normalised proprioception.
Actor and critic heads share the backbone, so the student can later be finetuned with PPO (the actor's log-std is a
parameter).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import torch
from rsl_rl.modules import EmpiricalNormalization
from torch import nn


@dataclass(frozen=True)
class StudentCfg:
    conv_channels: tuple[int, int] = (64, 128)  # the two 1-D convolutions (per-point MLP)
    point_mlp: tuple[int, int] = (256, 256)  # the two fully connected layers before max-pooling
    pool_before_mlp: bool = False  # true: max-pool after the convolutions, the two layers on the pooled feature
    head_hidden: tuple[int, ...] = (1024, 512, 512)  # actor and critic heads
    init_std: float = 0.8  # action std for PPO finetuning (DAgger uses the mean)

    def to_dict(self) -> dict:
        return asdict(self)


def _mlp(sizes: list[int], act_last: bool = False) -> nn.Sequential:
    layers: list[nn.Module] = []
    for i in range(len(sizes) - 1):
        layers.append(nn.Linear(sizes[i], sizes[i + 1]))
        if i < len(sizes) - 2 or act_last:
            layers.append(nn.ELU())
    return nn.Sequential(*layers)


class PointNetEncoder(nn.Module):
    """(B, P, 3) points -> (B, F) feature: conv1d(3->c1) -> conv1d(c1->c2) -> 2 x linear, max over points (or, with
    ``pool_before_mlp``, the max over points before the two linear layers)."""

    def __init__(self, cfg: StudentCfg):
        super().__init__()
        c1, c2 = cfg.conv_channels
        self.conv = nn.Sequential(nn.Conv1d(3, c1, 1), nn.ELU(), nn.Conv1d(c1, c2, 1), nn.ELU())
        self.fc = _mlp([c2, *cfg.point_mlp], act_last=True)
        self.out_dim = cfg.point_mlp[-1]
        self.pool_before_mlp = cfg.pool_before_mlp

    def forward(self, points: torch.Tensor) -> torch.Tensor:
        x = self.conv(points.transpose(1, 2))  # (B, c2, P)
        if self.pool_before_mlp:
            return self.fc(x.amax(dim=2))
        return self.fc(x.transpose(1, 2)).amax(dim=1)


class StudentPolicy(nn.Module):
    """PointNet backbone shared by a deterministic actor head (plus log-std) and a critic head."""

    def __init__(self, obs_dim: int, num_actions: int, cloud: slice, cfg: StudentCfg | None = None):
        super().__init__()
        cfg = StudentCfg() if cfg is None else cfg
        self.cfg, self.obs_dim, self.num_actions = cfg, obs_dim, num_actions
        self.cloud_start, self.cloud_stop = cloud.start, cloud.stop
        if (self.cloud_stop - self.cloud_start) % 3 or not 0 <= self.cloud_start < self.cloud_stop <= obs_dim:
            raise ValueError(f"point cloud slice {cloud} does not fit a {obs_dim}-d observation")
        proprio_dim = obs_dim - (self.cloud_stop - self.cloud_start)
        self.normalizer = EmpiricalNormalization(proprio_dim)
        self.encoder = PointNetEncoder(cfg)
        latent = proprio_dim + self.encoder.out_dim
        self.actor = _mlp([latent, *cfg.head_hidden, num_actions])
        self.critic = _mlp([latent, *cfg.head_hidden, 1])
        self.log_std = nn.Parameter(torch.full((num_actions,), float(torch.log(torch.tensor(cfg.init_std)))))

    def split(self, obs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """(proprioception, points (B, P, 3)) of a flat student observation."""
        if obs.shape[-1] != self.obs_dim:
            raise ValueError(f"student observation has {obs.shape[-1]} values, the network expects {self.obs_dim}")
        points = obs[:, self.cloud_start:self.cloud_stop].reshape(obs.shape[0], -1, 3)
        proprio = torch.cat([obs[:, :self.cloud_start], obs[:, self.cloud_stop:]], dim=-1)
        return proprio, points

    def latent(self, obs: torch.Tensor) -> torch.Tensor:
        proprio, points = self.split(obs)
        return torch.cat([self.normalizer(proprio), self.encoder(points)], dim=-1)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        """Deterministic action (the actor mean)."""
        return self.actor(self.latent(obs))

    def value(self, obs: torch.Tensor) -> torch.Tensor:
        return self.critic(self.latent(obs)).squeeze(-1)

    def update_normalization(self, obs: torch.Tensor) -> None:
        if self.training:
            self.normalizer.update(self.split(obs)[0])

    def spec(self) -> dict:
        """What :func:`build_student` needs to rebuild this network (stored in checkpoints)."""
        return {"obs_dim": self.obs_dim, "num_actions": self.num_actions,
                "cloud": [self.cloud_start, self.cloud_stop], "cfg": self.cfg.to_dict()}


def build_student(spec: dict) -> StudentPolicy:
    cfg = StudentCfg(**{k: tuple(v) if isinstance(v, list) else v for k, v in spec["cfg"].items()})
    return StudentPolicy(spec["obs_dim"], spec["num_actions"], slice(*spec["cloud"]), cfg)
