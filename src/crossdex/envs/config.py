"""Environment settings (``cfg/env.yaml``)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from crossdex.config import check_choice, from_dict, read_yaml
from crossdex.envs.rewards import RewardCfg
from crossdex.envs.start_states import check_stages
from crossdex.errors import ConfigError
from crossdex.hands import resolve_hands, train_hand_names
from crossdex.paths import CFG_DIR
from crossdex.scene.variants import check_scales

ACTION_MODES = ("eigengrasp", "raw")
ARM_ACTIONS = ("absolute", "delta", "cartesian")
SUCCESS_RULES = ("consecutive", "cumulative", "forced_lift")
RESET_NOISE_UNITS = ("rad", "range")
# the settings that make an episode's start distribution (cfg/starts.yaml names sets of them)
START_KEYS = ("arm_rest_pose", "reset_arm_noise", "reset_arm_noise_unit", "reset_hand_noise")
OWN_START = "own"  # a run's own start distribution, whatever its settings


def check_success_rule(rule: str) -> None:
    """A one-line :class:`ConfigError` unless ``rule`` is one of :data:`SUCCESS_RULES`."""
    check_choice("success_rule", rule, SUCCESS_RULES)


@dataclass(frozen=True)
class GraspEnvCfg:
    num_envs: int = 8192
    hands: tuple[str, ...] = field(default_factory=lambda: tuple(train_hand_names()))  # the registry's split
    objects: tuple[str, ...] = ("025_mug",)
    device: str = "cpu"
    seed: int = 0
    episode_length: int = 300
    action_mode: str = "eigengrasp"
    num_eigengrasps: int = 9
    retarget_objective: str = "dexpilot"
    allow_standin_retarget: bool = False
    action_moving_average: float = 0.1
    arm_action: str = "absolute"
    arm_delta_scale: float = 0.05
    arm_linear_scale: float = 0.01
    arm_angular_scale: float = 0.05
    arm_ik_damping: float = 1e-3
    obs_hand_dof: bool = False
    obs_embodiment_label: bool = False
    obs_mount_offset: bool = False
    student_obs: bool = False
    num_points: int = 512
    resample_points_every: int = 32
    log_every: int = 8
    obs_clip: float = 5.0
    success_steps: int = 60
    success_rule: str = "consecutive"
    fall_height: float = 0.2
    arm_rest_pose: tuple[float, ...] = (0.0,) * 6
    reset_arm_noise: float = 0.2
    reset_arm_noise_unit: str = "rad"
    reset_hand_noise: float = 0.0
    reset_object_xy_noise: float = 0.01
    mount_noise_std: float = 0.01
    friction_range: tuple[float, float] | None = None
    mass_range: tuple[float, float] | None = None
    object_scales: tuple[float, ...] | None = None
    max_joint_velocity: float = 100.0
    start_state_fraction: float = 0.0
    start_state_stages: tuple[str, ...] | None = None
    reward: RewardCfg = field(default_factory=RewardCfg)

    def __post_init__(self) -> None:
        check_choice("action_mode", self.action_mode, ACTION_MODES)
        if self.num_envs < len(self.hands):
            raise ConfigError(f"num_envs {self.num_envs} is smaller than the number of hands ({len(self.hands)})")
        check_success_rule(self.success_rule)
        check_choice("arm_action", self.arm_action, ARM_ACTIONS)
        for name, unit in (("arm_delta_scale", "rad"), ("arm_linear_scale", "m"), ("arm_angular_scale", "rad")):
            if not getattr(self, name) > 0.0:
                raise ConfigError(f"{name} {getattr(self, name)} must be > 0 ({unit} per step at action 1)")
        if len(self.arm_rest_pose) != 6 or not all(math.isfinite(float(q)) for q in self.arm_rest_pose):
            raise ConfigError(f"arm_rest_pose {list(self.arm_rest_pose)} must be 6 finite arm joint angles (rad)")
        check_choice("reset_arm_noise_unit", self.reset_arm_noise_unit, RESET_NOISE_UNITS)
        if self.reset_arm_noise_unit == "range" and not 0.0 <= self.reset_arm_noise <= 1.0:
            raise ConfigError(f"reset_arm_noise {self.reset_arm_noise} must be >= 0 and <= 1 (a fraction of the "
                              "joint limits)")
        if not self.reset_arm_noise >= 0.0:
            raise ConfigError(f"reset_arm_noise {self.reset_arm_noise} must be >= 0 (rad)")
        if not 0.0 <= self.reset_hand_noise <= 1.0:
            raise ConfigError(f"reset_hand_noise {self.reset_hand_noise} must be >= 0 and <= 1 (a fraction of each "
                              "hand joint's limits)")
        if not self.arm_ik_damping > 0.0:
            raise ConfigError(f"arm_ik_damping {self.arm_ik_damping} must be > 0 (without damping the least squares "
                              "are singular at the stretched rest pose)")
        if self.log_every < 1:
            raise ConfigError(f"log_every {self.log_every} must be >= 1 (steps between episode statistics)")
        if not 0.0 < self.action_moving_average <= 1.0:
            raise ConfigError(f"action_moving_average {self.action_moving_average} must be in (0, 1]")
        for name in ("friction_range", "mass_range"):
            r = getattr(self, name)
            if r is not None and not (len(r) == 2 and 0.0 < r[0] <= r[1]):
                raise ConfigError(f"{name} {list(r)} must be [low, high] with 0 < low <= high")
        if not 0.0 <= self.start_state_fraction <= 1.0:
            raise ConfigError(f"start_state_fraction {self.start_state_fraction} must be in [0, 1]")
        if self.start_state_fraction > 0 and self.object_scales is not None:
            raise ConfigError("start_state_fraction > 0 needs objects at their own size (start states are captured "
                              f"per hand and object at scale 1); got scales {list(self.object_scales)}")
        if self.start_state_stages is not None:
            try:
                check_stages(tuple(self.start_state_stages))
            except ValueError as exc:
                raise ConfigError(f"start_state_stages: {exc}") from None
        if self.object_scales is not None:
            check_scales(self.object_scales)
            if "box" in self.objects:
                raise ConfigError("object_scales: the primitive 'box' has one size; use YCB objects or drop "
                                  "object_scales")
        if not self.objects:
            raise ConfigError("objects is empty: name at least one YCB object (or 'box')")
        if len(set(self.objects)) != len(self.objects):
            raise ConfigError(f"objects {list(self.objects)} lists an object twice")
        if len(self.objects) > 1 and self.num_envs < len(self.hands) * len(self.objects):
            raise ConfigError(f"num_envs {self.num_envs} is smaller than hands x objects "
                              f"({len(self.hands)} x {len(self.objects)}): some object would get no world")


def named_starts() -> dict[str, dict[str, object]]:
    """The named start distributions of ``cfg/starts.yaml`` (each a mapping of :data:`START_KEYS`), plus
    :data:`OWN_START`, which changes nothing."""
    starts = read_yaml(CFG_DIR / "starts.yaml")
    for name, keys in starts.items():
        unknown = sorted(set(keys) - set(START_KEYS))
        if unknown:
            raise ConfigError(f"cfg/starts.yaml: start {name!r} sets {unknown}; valid keys: {', '.join(START_KEYS)}")
    return {OWN_START: {}, **starts}


def start_settings(name: str) -> dict[str, object]:
    """The settings of the named start distribution ``name`` (``own``: none); an unknown name is a one-line
    :class:`ConfigError` listing the valid ones."""
    starts = named_starts()
    check_choice("start", name, tuple(starts))
    return starts[name]


def start_values(cfg: GraspEnvCfg, settings: dict[str, object]) -> tuple:
    """The values of :data:`START_KEYS` in force in ``cfg`` under the start ``settings`` (lists as tuples): two
    starts with equal values draw from one distribution."""
    return tuple(tuple(v) if isinstance(v, (list, tuple)) else v
                 for v in (settings.get(k, getattr(cfg, k)) for k in START_KEYS))


def load_env_cfg(**overrides: object) -> GraspEnvCfg:
    """``cfg/env.yaml`` with keyword overrides; unknown keys raise :class:`ConfigError`."""
    data = read_yaml(CFG_DIR / "env.yaml")
    data.update(overrides)
    if isinstance(data.get("hands"), str):  # train, test, all or a comma-separated list (crossdex.hands)
        data["hands"] = resolve_hands(data["hands"])
    return from_dict(GraspEnvCfg, data, where="cfg/env.yaml")
