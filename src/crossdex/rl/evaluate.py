"""Success rates per hand (and per object) with a deterministic policy (the paper's 30-step criterion), and how
the other episodes ended (the object fell off the table, or time ran out)."""

from __future__ import annotations

import contextlib
import math
import time
from dataclasses import dataclass
from typing import Callable

import torch

from crossdex.envs import GraspEnv
from crossdex.envs.config import check_success_rule, start_settings
from crossdex.errors import ConfigError, CrossDexError
from crossdex.progress import progress_line

Policy = Callable[[object], torch.Tensor]  # observations (TensorDict) -> actions

FULL_EPISODES = 512  # episodes per hand of an evaluation on CUDA (the default)
PROGRESS_SECONDS = 10.0  # at most one progress line of an evaluation this often


def evaluation_episodes(episodes: int | None, device: str, envs_per_hand: int) -> int:
    """``episodes`` where the user gave a count, else the default: ``FULL_EPISODES`` on CUDA, on the CPU
    ``max(16, 2 * envs_per_hand)`` at most (a tiny CPU run stays quick)."""
    if episodes is not None:
        return episodes
    if str(device).startswith("cuda"):
        return FULL_EPISODES
    return min(FULL_EPISODES, max(16, 2 * envs_per_hand))


def _progress(label: str, counted: int, total: int, elapsed: float) -> None:
    print(f"{label} {progress_line(counted, total, elapsed, 'episodes')}", flush=True)


def _checked_list(text: str, option: str, what: str, check: Callable[[str], object]) -> list[str]:
    """``"a,b"`` -> ``["a", "b"]``, each passed through ``check`` (which raises ConfigError for a bad one); an empty
    list is a ConfigError naming ``option``."""
    items = [t.strip() for t in text.split(",") if t.strip()]
    if not items:
        raise ConfigError(f"{option} {text!r}: name at least one {what}")
    for item in items:
        check(item)
    return items


def parse_eval_rules(text: str) -> list[str]:
    """``"consecutive,forced_lift"`` -> the checked list of rules (a bad one is a ConfigError naming the valid ones)."""
    return _checked_list(text, "--eval-rules", "success rule", check_success_rule)


def parse_eval_starts(text: str) -> list[str]:
    """``"own,official"`` -> the checked list of start distributions (``own`` or a name of cfg/starts.yaml; a bad one
    is a ConfigError naming the valid ones)."""
    return _checked_list(text, "--eval-starts", "start distribution", start_settings)


def check_evaluated(hands: list[str], skipped: dict[str, str], required: tuple[str, ...] = ()) -> None:
    """Refuse an evaluation that skipped every hand, or a ``required`` one (a hand the policy trained with), instead
    of writing a result without numbers; a test hand without its retarget net may be skipped."""
    missing = [h for h in hands if h in skipped and (h in required or len(skipped) == len(hands))]
    if missing:
        raise CrossDexError(f"evaluation failed for hand {missing[0]!r}: {skipped[missing[0]]}")


@dataclass
class EpisodeCounts:
    """Per env: counted episodes, and those that ended in success or in a fall of the object."""

    finished: torch.Tensor
    successes: torch.Tensor
    falls: torch.Tensor


@torch.no_grad()
def rollout_counts(env: GraspEnv, policy: Policy, episodes_per_hand: int, criterion_steps: int = 30,
                   rest_pose: bool = True, success_rule: str = "consecutive") -> EpisodeCounts:
    """Count episodes per env until every hand has ``episodes_per_hand`` of them.

    An episode succeeds by ``criterion_steps`` lifted steps under ``success_rule`` (``GraspEnvCfg.success_rule``:
    in a row, the paper's text; in all; or held with frozen targets, the official code's test).

    Each env counts only its first ``ceil(episodes_per_hand / envs_of_its_hand)`` episodes, so every hand is
    scored on at least ``episodes_per_hand`` episodes. Episodes start from the rest pose; with ``rest_pose=False``
    as the env's ``start_state_fraction`` says (a diagnostic: from captured grasps).

    Prints a line naming the hands, episodes and rule, then at most every ``PROGRESS_SECONDS`` the episodes
    counted so far with an ETA (the check is a clock read per step; counting is one sync per line).
    """
    with env.rest_pose_starts() if rest_pose else contextlib.nullcontext():
        check_success_rule(success_rule)  # set on the env directly, past its config's own check
        env.success_steps, env.success_rule = criterion_steps, success_rule
        env.reset(torch.arange(env.num_envs, device=env.device))
        obs = env.get_observations_after_reset()
        need = torch.zeros(env.num_envs, dtype=torch.long, device=env.device)
        for sl in env.slices:
            need[sl] = math.ceil(episodes_per_hand / (sl.stop - sl.start))
        finished = torch.zeros_like(need)
        successes, falls = torch.zeros_like(need), torch.zeros_like(need)
        label, total = f"[eval {','.join(h.name for h in env.hands)}]", int(need.sum())
        print(f"{label} {episodes_per_hand} episodes per hand, rule {success_rule}, {criterion_steps}-step "
              f"criterion: {total} episodes on {env.num_envs} envs", flush=True)
        start = last = time.monotonic()
        while (finished < need).any():
            obs, _, done, extras = env.step(policy(obs))
            counting = done & (finished < need)
            successes += (counting & extras["success"]).long()
            falls += (counting & extras["fell"]).long()
            finished += counting.long()
            now = time.monotonic()
            if now - last >= PROGRESS_SECONDS:
                last = now
                _progress(label, int(finished.sum()), total, now - start)
        if last > start:  # a long evaluation: say how long it took
            _progress(label, total, total, time.monotonic() - start)
        return EpisodeCounts(finished, successes, falls)


def evaluate_outcomes(env: GraspEnv, policy: Policy, episodes_per_hand: int, criterion_steps: int = 30,
                      success_rule: str = "consecutive", rest_pose: bool = True) -> dict[str, dict[str, float]]:
    """``{hand: {"success": rate, "fall": rate}}`` with a deterministic ``policy`` (all objects pooled); the rest
    of the episodes ran out of time (or, rarely, exploded)."""
    c = rollout_counts(env, policy, episodes_per_hand, criterion_steps, rest_pose, success_rule)
    return {h.name: {"success": float(c.successes[sl].sum() / c.finished[sl].sum()),
                     "fall": float(c.falls[sl].sum() / c.finished[sl].sum())} for h, sl in zip(env.hands, env.slices)}


def evaluate(env: GraspEnv, policy: Policy, episodes_per_hand: int, criterion_steps: int = 30,
             rest_pose: bool = True, success_rule: str = "consecutive") -> dict[str, float]:
    """Success rate per hand with a deterministic ``policy`` (all objects of the env pooled; ``rest_pose`` and
    ``success_rule``: as in :func:`rollout_counts`)."""
    outcomes = evaluate_outcomes(env, policy, episodes_per_hand, criterion_steps, success_rule, rest_pose)
    return {h: r["success"] for h, r in outcomes.items()}


def evaluate_by_object(env: GraspEnv, policy: Policy, episodes_per_hand: int, criterion_steps: int = 30,
                       rest_pose: bool = True, success_rule: str = "consecutive") -> dict[str, dict[str, float]]:
    """Success rate per hand and object: ``{hand: {object: rate}}`` (each object gets its share of episodes)."""
    c = rollout_counts(env, policy, episodes_per_hand, criterion_steps, rest_pose, success_rule)
    table: dict[str, dict[str, float]] = {}
    for h, sl in zip(env.hands, env.slices):
        obj = env.object_index[sl]
        s, f = c.successes[sl], c.finished[sl]
        table[h.name] = {o: float(s[obj == i].sum() / f[obj == i].sum().clamp(min=1))
                         for i, o in enumerate(env.cfg.objects)}
    return table


@dataclass
class Fall:
    """One episode that ended with the object off the table."""

    hand: str
    step: int  # control step of the episode on which the object fell
    displacement: tuple[float, float]  # object xy moved from its start (world frame, m), just before the fall
    highest_height: float  # highest H of the episode before the fall (0.3 on the table, 0.6 the goal)


@torch.no_grad()
def rollout_falls(env: GraspEnv, policy: Policy, steps: int) -> tuple[list[Fall], dict[str, int]]:
    """Run ``policy`` for ``steps`` control steps from a reset of every env; returns each fall, and the number of
    episodes that ended per hand (for any reason)."""
    with env.rest_pose_starts():
        env.reset(torch.arange(env.num_envs, device=env.device))
        obs = env.get_observations_after_reset()
        hand_of = [env.hands[i].name for i in env.hand_index.tolist()]
        highest = torch.zeros(env.num_envs, device=env.device)
        falls: list[Fall] = []
        ended = {h.name: 0 for h in env.hands}
        for _ in range(steps):
            before = env.state()
            highest = torch.maximum(highest, before["height"])
            step = env.episode_length_buf.clone()
            moved = before["object_pos"][:, :2] - env.object_xy0
            obs, _, done, extras = env.step(policy(obs))
            for i in extras["fell"].nonzero().flatten().tolist():
                falls.append(Fall(hand_of[i], int(step[i]) + 1, (float(moved[i, 0]), float(moved[i, 1])),
                                  float(highest[i])))
            for i in done.nonzero().flatten().tolist():
                ended[hand_of[i]] += 1
            highest[done] = 0.0
        return falls, ended
