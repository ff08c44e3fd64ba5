"""The hand registry: one ``cfg/hands/<name>.yaml`` per hand, nothing hand-specific in code."""

from crossdex.hands.registry import (
    FINGER_ORDER,
    CoupledJoint,
    HandCfg,
    RetargetCfg,
    hand_names,
    hand_yaml,
    load_hand,
    resolve_hands,
    test_hand_names,
    train_hand_names,
)

__all__ = [
    "FINGER_ORDER",
    "CoupledJoint",
    "HandCfg",
    "RetargetCfg",
    "hand_names",
    "hand_yaml",
    "load_hand",
    "resolve_hands",
    "test_hand_names",
    "train_hand_names",
]
