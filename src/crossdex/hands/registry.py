"""Hand descriptions read from ``cfg/hands/*.yaml`` (see docs/adding-a-hand.md).

``CROSSDEX_HANDS`` names another folder of hand YAMLs to use instead of ``cfg/hands`` (a copy with an extra hand,
for trying one out). Each YAML is read only when its hand is used: a malformed one fails the commands that use
that hand, with its one-line message; the listings by split (``train``, ``test``) read only each file's split and
skip a file that is not a YAML mapping, with a warning naming it.
"""

from __future__ import annotations

import functools
import os
import sys
from dataclasses import dataclass, field
from pathlib import Path

from crossdex.config import from_dict, read_yaml
from crossdex.errors import ConfigError, UnknownNameError
from crossdex.hands.slots import FINGER_ORDER, check_label_slot
from crossdex.paths import CFG_DIR, asset_root, repo_relative

HANDS_DIR = Path(os.environ["CROSSDEX_HANDS"]).resolve() if os.environ.get("CROSSDEX_HANDS") else CFG_DIR / "hands"
SPLITS = ("train", "test")


@dataclass(frozen=True)
class CoupledJoint:
    """A joint that follows its driver: ``q_joint = multiplier * q_driver + offset`` (URDF ``<mimic>``)."""

    joint: str
    driver: str
    multiplier: float = 1.0
    offset: float = 0.0


@dataclass(frozen=True)
class RetargetCfg:
    """Per-hand retargeting settings."""

    scale: float = 1.0  # human keypoints are scaled by this factor before retargeting
    # Palm-link-frame directions of the middle finger and of the palm normal (out of the palm, the
    # side the fingers flex to); they define the human-wrist -> robot-palm rotation (docs/retargeting.md).
    finger_axis: tuple[float, ...] | None = None
    palm_normal: tuple[float, ...] | None = None


@dataclass(frozen=True)
class HandCfg:
    """One dexterous hand mounted on the RM65 arm."""

    name: str
    split: str  # "train" or "test" (unseen)
    urdf: str  # arm + hand URDF, relative to the asset root
    hand_urdf: str  # hand-only URDF, relative to the asset root
    mount_joint: str  # fixed joint arm_link6 -> hand root (its origin is the nominal mount offset)
    hand_root_link: str
    palm_link: str
    palm_offset: tuple[float, float, float]
    fingertip_links: tuple[str, ...]  # 3 to 5 links, thumb first
    actuated_joints: tuple[str, ...]
    coupled_joints: tuple[CoupledJoint, ...] = ()
    retarget: RetargetCfg = field(default_factory=RetargetCfg)
    # added to every set-back of the scripted top-down power grasp (m; crossdex.grasps.scripted): how much further
    # back along the fingers this hand's palm centre must sit for its closed fingers to wrap the object
    grasp_set_back: float = 0.0
    # Per fingertip link, the human finger it follows in retargeting and fills in the observation
    # (crossdex.hands.slots); default the first len(fingertip_links) of thumb, index, middle, ring, little.
    fingers: tuple[str, ...] = ()
    # Slot of the fixed-width one-hot hand label (crossdex.hands.slots); the shipped hands have theirs in code.
    label_slot: int | None = None

    def __post_init__(self) -> None:
        where = yaml_label(self.name)
        if self.split not in SPLITS:
            raise ConfigError(f"{where}: split {self.split!r} is not one of train, test")
        if len(self.palm_offset) != 3:
            raise ConfigError(f"{where}: palm_offset must have 3 numbers, got {len(self.palm_offset)}")
        n = len(self.fingertip_links)
        if not 3 <= n <= 5:
            raise ConfigError(f"{where}: fingertip_links needs 3 to 5 links (thumb first), got {n}")
        object.__setattr__(self, "fingers", check_fingers(tuple(self.fingers) or FINGER_ORDER[:n], n, where))
        object.__setattr__(self, "label_slot", check_label_slot(self.name, self.label_slot, where))
        actuated = set(self.actuated_joints)
        for c in self.coupled_joints:
            if c.driver not in actuated:
                raise ConfigError(f"{where}: coupled joint {c.joint!r} has driver {c.driver!r}, which is not actuated")
            if c.joint in actuated:
                raise ConfigError(f"{where}: joint {c.joint!r} is listed as both actuated and coupled")

    @property
    def joints(self) -> tuple[str, ...]:
        """All hand joints: actuated first, then coupled."""
        return self.actuated_joints + tuple(c.joint for c in self.coupled_joints)

    @property
    def num_dof(self) -> int:
        return len(self.actuated_joints) + len(self.coupled_joints)

    @property
    def num_actuated(self) -> int:
        return len(self.actuated_joints)

    @property
    def urdf_path(self) -> Path:
        return asset_root() / self.urdf

    @property
    def hand_urdf_path(self) -> Path:
        return asset_root() / self.hand_urdf


def check_fingers(fingers: tuple[str, ...], num_tips: int, where: str) -> tuple[str, ...]:
    """``fingers``: one distinct human finger per fingertip link, the thumb first."""
    bad = next((f for f in fingers if f not in FINGER_ORDER), None)
    if bad is not None:
        raise ConfigError(f"{where}: fingers entry {bad!r} is not one of {', '.join(FINGER_ORDER)}")
    if len(fingers) != num_tips:
        raise ConfigError(f"{where}: fingers names {len(fingers)} fingers for {num_tips} fingertip_links")
    if len(set(fingers)) != len(fingers) or fingers[0] != "thumb":
        raise ConfigError(f"{where}: fingers {list(fingers)} must start with thumb and name each finger once")
    return fingers


def hand_names() -> list[str]:
    """Every hand with a YAML file in the registry folder (cfg/hands, or ``CROSSDEX_HANDS``)."""
    return sorted(p.stem for p in HANDS_DIR.glob("*.yaml"))


def yaml_label(name: str) -> str:
    """How messages name hand ``name``'s YAML: ``cfg/hands/<name>.yaml``, or its path in ``CROSSDEX_HANDS``."""
    return repo_relative(HANDS_DIR / f"{name}.yaml")


def hand_yaml(name: str) -> Path:
    """The YAML file of hand ``name``; unknown names raise an error listing the valid ones."""
    path = HANDS_DIR / f"{name}.yaml"
    if not path.is_file():
        raise UnknownNameError("hand", name, hand_names())
    return path


def load_hand(name: str) -> HandCfg:
    """The registry entry of ``name``; unknown names raise an error listing the valid ones."""
    return _load_hand(hand_yaml(name))


@functools.cache
def _load_hand(path: Path) -> HandCfg:
    name = path.stem
    data = read_yaml(path)
    if data.get("name", name) != name:
        raise ConfigError(f"{path}: name {data['name']!r} differs from the file name {name!r}")
    data.setdefault("name", name)
    return from_dict(HandCfg, data, where=yaml_label(name))


def hands_of_split(split: str) -> list[str]:
    """The hands whose YAML says ``split: <split>``, read without checking the rest (a hand is checked where it is
    used); a file that is not a YAML mapping is skipped with a warning naming it."""
    names = []
    for name in hand_names():
        try:
            if read_yaml(HANDS_DIR / f"{name}.yaml").get("split") == split:
                names.append(name)
        except ConfigError as exc:
            print(f"warning: hand {name} skipped: {exc}", file=sys.stderr)
    return names


def train_hand_names() -> list[str]:
    return hands_of_split("train")


def test_hand_names() -> list[str]:
    return hands_of_split("test")


def resolve_hands(spec: str | list[str]) -> list[str]:
    """``"train"``, ``"test"``, ``"all"`` or a comma-separated list of hand names."""
    if isinstance(spec, str):
        groups = {"train": train_hand_names, "test": test_hand_names, "all": hand_names}
        if spec in groups:
            return groups[spec]()
        spec = [s.strip() for s in spec.split(",") if s.strip()]
    for name in spec:
        load_hand(name)
    return list(spec)
