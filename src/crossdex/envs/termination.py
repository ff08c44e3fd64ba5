"""When an episode ends: success under the env's success rule, and worlds whose state exploded.

Success rules (``success_rule``, :data:`crossdex.envs.config.SUCCESS_RULES`): ``consecutive``: ``success_steps``
lifted steps in a row; ``cumulative``: that many lifted steps in the episode; ``forced_lift`` (the official code's
test): at the first lifted step the targets freeze (the arm where it is, the hand where it is driven) and after
``success_steps`` frozen steps the env succeeds if the hand is still near the object, else its hold is over
unsuccessfully. The fall, time-out and reward terms are in :mod:`crossdex.envs.rewards` and the env.
"""

from __future__ import annotations

from collections.abc import Sequence

import torch

from crossdex.envs.hand_group import HandGroup


class SuccessCounter:
    """Per-env lifted-step counts and forced-lift holds under ``rule``; ``rule`` and ``steps`` may be changed
    between steps (evaluations set them)."""

    def __init__(self, rule: str, steps: int, num_envs: int, device: torch.device):
        self.rule, self.steps = rule, steps
        self.lift_count = torch.zeros(num_envs, dtype=torch.long, device=device)
        self.holding = torch.zeros(num_envs, dtype=torch.bool, device=device)  # forced_lift: targets frozen

    @property
    def holds(self) -> bool:
        """Whether the rule freezes targets (``forced_lift``)."""
        return self.rule == "forced_lift"

    def update(self, lift: torch.Tensor, near: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor | None]:
        """``(success, hold over, holds started)`` per env after a step whose ``lift`` (object in the goal band, hand
        near it) and ``near`` (hand near the object) are given; the third is None unless the rule holds, else the
        envs whose targets must freeze now."""
        if not self.holds:
            kept = self.lift_count if self.rule == "cumulative" else torch.zeros_like(self.lift_count)
            self.lift_count.copy_(torch.where(lift, self.lift_count + 1, kept))
            return self.lift_count >= self.steps, torch.zeros_like(lift), None
        self.lift_count.add_(self.holding.long())  # frozen steps done
        start = lift & ~self.holding
        self.holding.logical_or_(start)
        over = self.holding & (self.lift_count >= self.steps)
        return over & near, over & ~near, start

    def clear(self, mask: torch.Tensor) -> None:
        """Start the counts and holds of the envs where ``mask`` anew."""
        self.lift_count.masked_fill_(mask, 0)
        self.holding.masked_fill_(mask, False)


def exploded(groups: Sequence[HandGroup], max_joint_velocity: float) -> torch.Tensor:
    """Per env: a joint speed above ``max_joint_velocity`` or a non-finite position (a NaN velocity fails too)."""
    ok = [(g.qvel.abs() <= max_joint_velocity).all(-1) & torch.isfinite(g.qpos).all(-1) for g in groups]
    return ~torch.cat(ok)
