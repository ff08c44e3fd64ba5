"""Fixed-width per-hand terms of the policy's input and output, the same for every registry.

* The one-hot hand label (``obs_embodiment_label``) has :data:`LABEL_WIDTH` slots. A hand's slot is its YAML's
  ``label_slot``; the six shipped hands keep the slots they had when the label was ordered by name
  (:data:`SHIPPED_LABEL_SLOTS`), so registering a hand changes neither the width nor any other hand's slot.
* The fingertip block holds :data:`OBS_FINGERS` (thumb, index, middle, ring): each slot the robot finger that
  follows that human finger (the YAML's ``fingers``); a slot whose human finger the hand lacks repeats the nearest
  present finger (:func:`obs_tip_indices`), so a three-finger hand fills the same 4 x 3 numbers. The little finger
  is left out, so four- and five-finger hands match.
* The raw joint block (``action_mode: raw`` actions, ``obs_hand_dof``) has :data:`MAX_HAND_DOF` entries, the DoF of
  the largest shipped hand (Shadow); a hand with more joints cannot use these terms.
"""

from __future__ import annotations

from collections.abc import Sequence

import torch

from crossdex.errors import ConfigError

FINGER_ORDER = ("thumb", "index", "middle", "ring", "little")  # the human fingers, thumb first
OBS_FINGERS = FINGER_ORDER[:4]
LABEL_WIDTH = 16
SHIPPED_LABEL_SLOTS = {"ability": 0, "allegro": 1, "inspire": 2, "leap": 3, "shadow": 4, "svh": 5}
MAX_HAND_DOF = 22


def check_label_slot(name: str, slot: int | None, where: str) -> int:
    """The label slot of hand ``name``: its declared ``slot`` (free, within the width) or its shipped one."""
    shipped = SHIPPED_LABEL_SLOTS.get(name)
    free = ", ".join(str(s) for s in range(LABEL_WIDTH) if s not in SHIPPED_LABEL_SLOTS.values())
    if slot is None:
        if shipped is None:
            raise ConfigError(f"{where}: label_slot missing; give one of the free slots {free} "
                              f"(the hand label's fixed width is {LABEL_WIDTH}, docs/adding-a-hand.md)")
        return shipped
    if isinstance(slot, bool) or not isinstance(slot, int) or not 0 <= slot < LABEL_WIDTH:
        raise ConfigError(f"{where}: label_slot {slot!r} is not an integer in 0..{LABEL_WIDTH - 1}")
    owner = next((h for h, s in SHIPPED_LABEL_SLOTS.items() if s == slot and h != name), None)
    if owner is not None or (shipped is not None and slot != shipped):
        taken = owner or name
        raise ConfigError(f"{where}: label_slot {slot} is {taken}'s (slot {SHIPPED_LABEL_SLOTS[taken]}); "
                          f"free slots: {free}")
    return slot


def label_slots(hands: Sequence[str], slots: Sequence[int]) -> list[int]:
    """``slots`` of ``hands``, checked to differ (two hands of one batch cannot share a label)."""
    seen: dict[int, str] = {}
    for hand, slot in zip(hands, slots):
        if slot in seen and seen[slot] != hand:
            raise ConfigError(f"hands {seen[slot]} and {hand} both declare label_slot {slot}; give one another slot")
        seen[slot] = hand
    return list(slots)


def one_hot_labels(slots: Sequence[int], hand_index: torch.Tensor) -> torch.Tensor:
    """(num_envs, LABEL_WIDTH) one-hot labels of envs whose hand (``hand_index``, into ``slots``) has that slot."""
    ids = torch.tensor(list(slots), device=hand_index.device)
    return torch.nn.functional.one_hot(ids[hand_index], LABEL_WIDTH).float()


def check_hand_dof(name: str, num_dof: int, term: str) -> None:
    """A hand of more than :data:`MAX_HAND_DOF` joints cannot use the raw joint block ``term``."""
    if num_dof > MAX_HAND_DOF:
        raise ConfigError(f"hand {name} has {num_dof} joints; {term} holds at most {MAX_HAND_DOF} "
                          "(a fixed width, crossdex.hands.slots); use eigengrasp actions without obs_hand_dof")


def obs_tip_indices(fingers: Sequence[str]) -> list[int]:
    """Per slot of :data:`OBS_FINGERS`, the index into ``fingers`` (a hand's fingertips, thumb first) of the tip
    observed there: the finger that follows that human finger, else the nearest present non-thumb finger (ties go to
    the one nearer the index finger). ``("thumb", "index", "middle")`` gives ``[0, 1, 2, 2]``."""
    order = {f: i for i, f in enumerate(FINGER_ORDER)}
    others = [f for f in fingers if f != "thumb"]
    picks = []
    for slot in OBS_FINGERS:
        if slot in fingers:
            picks.append(fingers.index(slot))
        else:
            nearest = min(others, key=lambda f: (abs(order[f] - order[slot]), order[f]))
            picks.append(fingers.index(nearest))
    return picks
