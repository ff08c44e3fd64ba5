"""A three-finger test hand, Allegro without its ring finger, registered in a temporary copy of the registry."""

from __future__ import annotations

import shutil
from pathlib import Path

from crossdex.hands import registry
from crossdex.hands.derive import derive_hand

THREE_FINGER = "allegro3"
THREE_FINGER_SLOT = 6  # the first free slot of the hand label


def registry_with_three_finger_hand(root: Path, split: str = "test") -> Path:
    """``root/hands``: every YAML of the registry plus :data:`THREE_FINGER` (its URDFs in ``root/robots``), which
    is kept as it is where the registry has it already (the suite run with it registered)."""
    hands = root / "hands"
    hands.mkdir(parents=True)
    for path in registry.HANDS_DIR.glob("*.yaml"):
        shutil.copy(path, hands / path.name)
    if not (hands / f"{THREE_FINGER}.yaml").is_file():
        derive_hand("allegro", ["ring"], THREE_FINGER, THREE_FINGER_SLOT, robots=root / "robots", out=hands,
                    split=split)
    return hands
