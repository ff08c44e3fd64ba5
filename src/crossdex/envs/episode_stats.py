"""Statistics of the episodes that end, per hand, gathered on the device and reported every few steps.

A step adds its finished episodes to running sums without leaving the device; every ``log_every`` steps
:meth:`EpisodeStats.take` turns the sums into the step-info means (``Success/<hand>``, ``Fall/<hand>``,
``Episode_length/<hand>``, ``Episode_Reward/<term>``) with one host sync, and starts over. Each mean is over the
episodes that ended in those steps; a hand none of whose episodes ended has no entry (rsl-rl's logger skips
missing keys). Per step, ``if done.any()`` and boolean-mask means would cost a sync for every hand.
"""

from __future__ import annotations

from collections.abc import Sequence

import torch


class EpisodeStats:
    def __init__(self, hand_names: Sequence[str], hand_index: torch.Tensor, terms: Sequence[str], log_every: int):
        if log_every < 1:
            raise ValueError(f"log_every must be >= 1 step, got {log_every}")
        self.hand_names, self.terms, self.log_every = list(hand_names), list(terms), log_every
        self.hand_index = hand_index.long()
        dev = hand_index.device
        # per hand: episodes ended, successes, falls, summed lengths
        self._per_hand = torch.zeros(4, len(self.hand_names), device=dev)
        self._rewards = torch.zeros(len(self.terms), device=dev)  # summed episode returns of the ended episodes

    def add(self, done: torch.Tensor, success: torch.Tensor, fell: torch.Tensor, length: torch.Tensor,
            episode_sums: dict[str, torch.Tensor]) -> None:
        """Add this step's ended episodes (``done``) and their outcome, length and per-term returns."""
        d = done.float()
        rows = torch.stack([d, d * success.float(), d * fell.float(), d * length.float()])
        self._per_hand.index_add_(1, self.hand_index, rows)
        self._rewards.add_(torch.stack([(d * episode_sums[k]).sum() for k in self.terms]))

    def take(self, step: int) -> dict[str, torch.Tensor]:
        """The means since the last report if ``step`` is a reporting step (one host sync), else ``{}``."""
        if step % self.log_every:
            return {}
        per_hand, rewards = self._per_hand.clone(), self._rewards.clone()
        self._per_hand.zero_()
        self._rewards.zero_()
        ended = per_hand[0].tolist()  # the sync
        log: dict[str, torch.Tensor] = {}
        for i, name in enumerate(self.hand_names):
            if ended[i] > 0:
                log[f"Success/{name}"] = per_hand[1, i] / ended[i]
                log[f"Fall/{name}"] = per_hand[2, i] / ended[i]
                log[f"Episode_length/{name}"] = per_hand[3, i] / ended[i]
        if sum(ended) > 0:
            log.update({f"Episode_Reward/{k}": rewards[j] / sum(ended) for j, k in enumerate(self.terms)})
        return log
