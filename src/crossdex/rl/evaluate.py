"""Success rates per hand (and per object) with a deterministic policy (the paper's 30-step criterion), and how
the other episodes ended (the object fell off the table, or time ran out)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import torch

from crossdex.envs import GraspEnv

Policy = Callable[[object], torch.Tensor]  # observations (TensorDict) -> actions


@dataclass
class EpisodeCounts:
    """Per env: counted episodes, and those that ended in success or in a fall of the object."""

    finished: torch.Tensor
    successes: torch.Tensor
    falls: torch.Tensor


@torch.no_grad()
def rollout_counts(env: GraspEnv, policy: Policy, episodes_per_hand: int, criterion_steps: int = 30
                   ) -> EpisodeCounts:
    """Count episodes per env until every hand has ``episodes_per_hand`` of them.

    Each env counts only its first ``ceil(episodes_per_hand / envs_of_its_hand)`` episodes, so every hand is
    scored on at least ``episodes_per_hand`` episodes.
    """
    env.success_steps = criterion_steps
    env.reset(torch.arange(env.num_envs, device=env.device))
    obs = env.get_observations_after_reset()
    need = torch.zeros(env.num_envs, dtype=torch.long, device=env.device)
    for sl in env.slices:
        need[sl] = math.ceil(episodes_per_hand / (sl.stop - sl.start))
    finished = torch.zeros_like(need)
    successes, falls = torch.zeros_like(need), torch.zeros_like(need)
    while (finished < need).any():
        obs, _, done, extras = env.step(policy(obs))
        counting = done & (finished < need)
        successes += (counting & extras["success"]).long()
        falls += (counting & extras["fell"]).long()
        finished += counting.long()
    return EpisodeCounts(finished, successes, falls)


def evaluate_outcomes(env: GraspEnv, policy: Policy, episodes_per_hand: int, criterion_steps: int = 30
                      ) -> dict[str, dict[str, float]]:
    """``{hand: {"success": rate, "fall": rate}}`` with a deterministic ``policy`` (all objects pooled); the rest
    of the episodes ran out of time (or, rarely, exploded)."""
    c = rollout_counts(env, policy, episodes_per_hand, criterion_steps)
    return {h.name: {"success": float(c.successes[sl].sum() / c.finished[sl].sum()),
                     "fall": float(c.falls[sl].sum() / c.finished[sl].sum())} for h, sl in zip(env.hands, env.slices)}


def evaluate(env: GraspEnv, policy: Policy, episodes_per_hand: int, criterion_steps: int = 30) -> dict[str, float]:
    """Success rate per hand with a deterministic ``policy`` (all objects of the env pooled)."""
    return {h: r["success"] for h, r in evaluate_outcomes(env, policy, episodes_per_hand, criterion_steps).items()}


def evaluate_by_object(env: GraspEnv, policy: Policy, episodes_per_hand: int, criterion_steps: int = 30
                       ) -> dict[str, dict[str, float]]:
    """Success rate per hand and object: ``{hand: {object: rate}}`` (each object gets its share of episodes)."""
    c = rollout_counts(env, policy, episodes_per_hand, criterion_steps)
    table: dict[str, dict[str, float]] = {}
    for h, sl in zip(env.hands, env.slices):
        obj = env.object_index[sl]
        s, f = c.successes[sl], c.finished[sl]
        table[h.name] = {o: float(s[obj == i].sum() / f[obj == i].sum().clamp(min=1))
                         for i, o in enumerate(env.cfg.objects)}
    return table
