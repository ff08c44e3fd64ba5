"""Hand descriptions read from ``cfg/hands/*.yaml`` (see docs/adding-a-hand.md)."""

from __future__ import annotations

import functools
from dataclasses import dataclass, field
from pathlib import Path

from crossdex.config import from_dict, read_yaml
from crossdex.errors import ConfigError, UnknownNameError
from crossdex.paths import CFG_DIR, asset_root

HANDS_DIR = CFG_DIR / "hands"
FINGER_ORDER = ("thumb", "index", "middle", "ring", "little")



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
    fingertip_links: tuple[str, ...]  # thumb, index, middle, ring[, little]
    actuated_joints: tuple[str, ...]
    coupled_joints: tuple[CoupledJoint, ...] = ()
    retarget: RetargetCfg = field(default_factory=RetargetCfg)
    # added to every set-back of the scripted top-down power grasp (m; crossdex.envs.scripted_grasp): how much further
    # back along the fingers this hand's palm centre must sit for its closed fingers to wrap the object
    grasp_set_back: float = 0.0

    def __post_init__(self) -> None:
        where = f"cfg/hands/{self.name}.yaml"
        if self.split not in ("train", "test"):
            raise ConfigError(f"{where}: split {self.split!r} is not one of train, test")
        if len(self.palm_offset) != 3:
            raise ConfigError(f"{where}: palm_offset must have 3 numbers, got {len(self.palm_offset)}")
        if len(self.fingertip_links) not in (4, 5):
            raise ConfigError(f"{where}: fingertip_links needs 4 or 5 links (thumb first), got {len(self.fingertip_links)}")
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


def hand_names() -> list[str]:
    """Every hand with a YAML file under cfg/hands."""
    return sorted(p.stem for p in HANDS_DIR.glob("*.yaml"))


@functools.cache
def load_hand(name: str) -> HandCfg:
    """The registry entry of ``name``; unknown names raise an error listing the valid ones."""
    path = HANDS_DIR / f"{name}.yaml"
    if not path.is_file():
        raise UnknownNameError("hand", name, hand_names())
    data = read_yaml(path)
    if data.get("name", name) != name:
        raise ConfigError(f"{path}: name {data['name']!r} differs from the file name {name!r}")
    data.setdefault("name", name)
    return from_dict(HandCfg, data, where=f"cfg/hands/{name}.yaml")


def train_hand_names() -> list[str]:
    return [h for h in hand_names() if load_hand(h).split == "train"]


def test_hand_names() -> list[str]:
    return [h for h in hand_names() if load_hand(h).split == "test"]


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
