"""The paper's reward (CrossDex, appendix): r = r_dis + r_height + r_xy + r_success.

All inputs are per-env tensors; every term is returned separately so it can be logged.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch


OBJECT_POINTS = ("com", "base")
LIFT_BONUSES = ("near", "at_goal")


@dataclass(frozen=True)
class RewardCfg:
    # Which point of the object the distances and the height H refer to. "com": the centre of mass, with H its
    # height minus its rest height above the object base (so H = 0.3 on the table, upright or not, and tipping an
    # object over does not look like lifting it); "base": the object frame origin (the base of a YCB mesh).
    object_point: str = "com"
    # r_dis caps each distance here (the official code's 0.5 m), so a hand flung far away is not punished without
    # bound; the "near" tests and the success condition use the raw distances. None: no cap.
    distance_clip: float | None = 0.5
    goal_height: float = 0.6  # H target (m); H starts at the table top, 0.3
    # Where r_height's last term 1 / (|H - goal| + 1) is paid: "near": whenever the hand is near the object (the
    # paper's formula), so a hand resting at the object on the table earns 0.77 a step; "at_goal": only within
    # height_tolerance of the goal height (the official code's reward_v2 "bonus"), where that hand earns 0.
    lift_bonus: str = "near"
    height_tolerance: float = 0.05
    tip_near: float = 0.12  # mean fingertip-object distance that counts as "near"
    palm_near: float = 0.15  # palm-object distance that counts as "near"
    tip_weight: float = 2.0
    palm_weight: float = 1.0
    xy_weight: float = 0.3
    success_bonus: float = 200.0
    # Subtracted on the step the object falls off the table (r_fall; not in the paper, which has 0). Falling ends
    # the episode with no future reward, so while the per-step reward is negative a policy gains by sweeping the
    # object off the table: see docs/training.md.
    fall_penalty: float = 0.0
    # Once the object is farther than this (m) in xy from its start, r_height is 0 and no step counts as lifted (the
    # official code's max_horizontal_offset, 0.4); None: no such limit (the paper's text).
    max_horizontal_offset: float | None = None

    def __post_init__(self) -> None:
        from crossdex.config import check_choice
        from crossdex.errors import ConfigError

        check_choice("reward.object_point", self.object_point, OBJECT_POINTS)
        check_choice("reward.lift_bonus", self.lift_bonus, LIFT_BONUSES)
        if self.max_horizontal_offset is not None and not self.max_horizontal_offset > 0.0:
            raise ConfigError(f"reward.max_horizontal_offset {self.max_horizontal_offset} must be > 0 (m) or null")


def near_object(tip_dist: torch.Tensor, palm_dist: torch.Tensor, cfg: RewardCfg) -> torch.Tensor:
    """The hand is near the object: mean tip distance or palm distance under its threshold."""
    return (tip_dist < cfg.tip_near) | (palm_dist < cfg.palm_near)


def within_offset(xy_dist: torch.Tensor, cfg: RewardCfg) -> torch.Tensor:
    """The object is within ``cfg.max_horizontal_offset`` of its start in xy (everywhere, without a limit)."""
    if cfg.max_horizontal_offset is None:
        return torch.ones_like(xy_dist, dtype=torch.bool)
    return xy_dist <= cfg.max_horizontal_offset


def lifted(height: torch.Tensor, tip_dist: torch.Tensor, palm_dist: torch.Tensor, xy_dist: torch.Tensor,
           cfg: RewardCfg) -> torch.Tensor:
    """The success condition of one step: object at the goal height, hand still near it (and the object within the
    horizontal offset limit, if any)."""
    return ((height - cfg.goal_height).abs() <= cfg.height_tolerance) & (
        (tip_dist <= cfg.tip_near) | (palm_dist <= cfg.palm_near)) & within_offset(xy_dist, cfg)


def reward_terms(tip_dist: torch.Tensor, palm_dist: torch.Tensor, height: torch.Tensor, xy_dist: torch.Tensor,
                 success: torch.Tensor, cfg: RewardCfg) -> dict[str, torch.Tensor]:
    """The four terms of the paper's reward.

    ``tip_dist``: mean fingertip-object distance; ``palm_dist``: palm-object distance; ``height``: object base
    height H; ``xy_dist``: horizontal distance of the object from its start; ``success``: bool, this step
    completes the required run of consecutive lifted steps.
    """
    if cfg.distance_clip is not None:
        tip_dist, palm_dist = tip_dist.clamp(max=cfg.distance_clip), palm_dist.clamp(max=cfg.distance_clip)
    r_dis = -cfg.tip_weight * tip_dist - cfg.palm_weight * palm_dist
    err = (height - cfg.goal_height).abs()
    bonus = 1.0 / (err + 1.0)
    if cfg.lift_bonus == "at_goal":
        bonus = torch.where(err <= cfg.height_tolerance, bonus, torch.zeros_like(bonus))
    shaped = 0.9 - 2.0 * err + (height - cfg.goal_height) + bonus
    paid = near_object(tip_dist, palm_dist, cfg) & within_offset(xy_dist, cfg)
    r_height = torch.where(paid, shaped, torch.zeros_like(shaped))
    r_xy = -cfg.xy_weight * xy_dist
    r_success = cfg.success_bonus * success.to(tip_dist.dtype)
    return {"r_dis": r_dis, "r_height": r_height, "r_xy": r_xy, "r_success": r_success}


def fall_term(fell: torch.Tensor, cfg: RewardCfg) -> torch.Tensor:
    """``r_fall``: minus ``cfg.fall_penalty`` where the object fell off the table this step."""
    return -cfg.fall_penalty * fell.float()
