"""Cartesian arm actions: a palm twist in the arm base frame -> arm joint steps (damped least squares).

``arm_action: cartesian`` (cfg/env.yaml) reads the 6 arm actions as a twist of the palm site, in the arm base frame
(the frame of the observations): ``v = arm_linear_scale * a[:3]`` (m per control step) and
``w = arm_angular_scale * a[3:6]`` (rad per control step). The arm targets move by
``dq = J^T (J J^T + damping I)^-1 [v; w]``, with ``J`` the palm's 6x6 Jacobian over the arm's hinge joints at the
current state, scaled down (direction kept) where a joint would move more than ``arm_delta_scale``. The rest pose
(arm stretched out) is close to singular, so there some twists move the palm little until the arm bends. Not in the
paper: with it "move the palm towards the object" and "lift" are single directions of the action space instead of
configuration-dependent joint combinations (docs/training.md).
"""

from __future__ import annotations

import torch

from crossdex.utils.math import quat_apply


def palm_jacobian(anchor: torch.Tensor, axis: torch.Tensor, site: torch.Tensor,
                  world_to_base: torch.Tensor) -> torch.Tensor:
    """(n, 6, 6) Jacobian of the palm site's twist (linear; angular, arm base frame) over the arm's hinge joints.

    ``anchor`` and ``axis`` (n, 6, 3): the joints' world anchors and unit axes (MuJoCo's ``xanchor``, ``xaxis``);
    ``site`` (n, 3): the palm site's world position; ``world_to_base`` (4,): the quaternion from world to base frame.
    Column ``j`` is ``[axis_j x (site - anchor_j); axis_j]``.
    """
    to_base = lambda v: quat_apply(world_to_base.expand(*v.shape[:-1], 4), v)  # noqa: E731
    linear = torch.cross(axis, site[:, None] - anchor, dim=-1)
    return torch.cat([to_base(linear), to_base(axis)], dim=-1).transpose(1, 2)  # (n, joint, 6) -> (n, 6, joint)


def joint_step(jacobian: torch.Tensor, twist: torch.Tensor, damping: float, max_step: float) -> torch.Tensor:
    """(n, 6) joint step of damped least squares for the wanted (n, 6) twist, scaled so that no joint moves more
    than ``max_step``."""
    eye = torch.eye(jacobian.shape[1], device=jacobian.device, dtype=jacobian.dtype)
    gram = jacobian @ jacobian.transpose(1, 2) + damping * eye
    # solve_ex: no error check, which would wait for the GPU; with damping > 0 the system is never singular
    solution = torch.linalg.solve_ex(gram, twist[..., None]).result
    dq = (jacobian.transpose(1, 2) @ solution).squeeze(-1)
    largest = dq.abs().amax(dim=-1, keepdim=True)
    return dq * (max_step / largest.clamp_min(max_step))


def twist_scales(linear: float, angular: float, device: torch.device) -> torch.Tensor:
    """(6,) twist per unit of action: ``linear`` m for the first three, ``angular`` rad for the last three."""
    return torch.tensor([linear] * 3 + [angular] * 3, device=device)
