"""The start-state settings the learning runs share (distillation, finetuning; not in the paper).

``fraction`` starts that share of the training resets from the object's captured states (the teachers'
curriculum, ``crossdex start-states``); ``eval_from_start_states`` scores the final evaluation from the captured
``pregrasp,grasp`` states (or ``stages``) instead of the rest pose, a diagnostic whose result JSON is a
``grasp_start_eval`` (kept out of the tables). Start states are captured per hand and object; over several objects
each world starts from the states of the object it holds.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from crossdex.envs.start_states import EVAL_STAGES


@dataclass(frozen=True)
class StartStateOptions:
    """``--start-state-fraction``, ``--start-stages`` (None: all in training, EVAL_STAGES in an evaluation) and
    ``--eval-from-start-states``."""

    fraction: float = 0.0
    stages: tuple[str, ...] | None = None
    eval_from_start_states: bool = False

    def settings(self, evaluation: bool) -> dict[str, Any]:
        """The env's ``start_state_fraction`` and ``start_state_stages``: the training env's from the options; an
        evaluation env's from captured states only with ``eval_from_start_states``."""
        if evaluation:
            on = self.eval_from_start_states
            return {"start_state_fraction": 1.0 if on else 0.0,
                    "start_state_stages": (self.stages or EVAL_STAGES) if on else None}
        return {"start_state_fraction": self.fraction, "start_state_stages": self.stages}

    def config(self) -> dict[str, Any]:
        """What a result JSON's config records of these options."""
        return {"start_state_fraction": self.fraction,
                "start_state_stages": None if self.stages is None else list(self.stages),
                "from_start_states": self.eval_from_start_states}

    def result_name(self, kind: str, what: str, tool: str) -> tuple[str, str]:
        """``(kind, what)`` of a run's result JSON: ``(kind, what)``, or when evaluated from start states a
        ``grasp_start_eval`` named ``<tool>-<what>`` (kept out of the tables)."""
        return ("grasp_start_eval", f"{tool}-{what}") if self.eval_from_start_states else (kind, what)
