"""How far does a policy get towards a grasp? A deterministic rollout of a checkpoint from the rest pose (or from
the captured start states), per hand: how close the fingertips and the palm came to the object, for how many steps
they were "near" (the reward's r_height condition), how high the object went, where the palm was at the pose step
(offset from the object's centre, world frame, and the palm normal's z: -1 is facing down), how far the fingers had
closed (the actuated joints projected on the scripted grasp's open -> closed motion: 0 open, 1 the closed power
grasp) and how freely the arm can move the palm (the smallest singular value of the palm's linear Jacobian).

With a finish step the script takes over each env where the policy left it, closes the hand (the arm held) and lifts
the palm straight up by the height the object still needs, and the report adds each hand's success and highest H.
Each env is followed until its first episode ends.
"""

from __future__ import annotations

import time

import mujoco
import numpy as np
import torch

from crossdex.envs import GraspEnv
from crossdex.envs.actions import unscale_from_limits
from crossdex.envs.grasp_env import NUM_ARM
from crossdex.envs.rewards import near_object
from crossdex.grasps.scripted import grasp_hand_actions
from crossdex.rl.rollout_report import Rollout, RolloutSettings, report_per_hand
from crossdex.scene.ik import reach

CLOSE_STEPS, LIFT_STEPS = 40, 120  # the scripted finish: close with the arm held, then lift over half, then hold


def palm_normals(env: GraspEnv) -> torch.Tensor:
    """The palm normal of every env in the world frame, (num_envs, 3)."""
    out = []
    for g in env.groups:
        xmat = g.sim.view(g.sim.data.site_xmat)[:, g.palm_site].reshape(-1, 3, 3)
        out.append(xmat @ torch.tensor(g.hand.retarget.palm_normal, dtype=xmat.dtype, device=xmat.device))
    return torch.cat(out)


def closure_lines(env: GraspEnv) -> list[tuple[torch.Tensor, torch.Tensor]]:
    """Per hand group, the actuated joints of the open power grasp and the step from it to the closed one (first
    eigengrasp at its min / max, through the hand's retarget network); constant, so computed once per rollout."""
    acts = {k: v.to(env.device)[None] for k, v in grasp_hand_actions(env).items()}
    lines = []
    for i, g in enumerate(env.groups):
        q_open, q_closed = env.hand_targets(i, acts["open"])[0], env.hand_targets(i, acts["closed"])[0]
        lines.append((q_open, q_closed - q_open))
    return lines


def palm_reach_sigma(env: GraspEnv) -> torch.Tensor:
    """How freely each env's arm can move its palm: the smallest singular value of the palm's linear Jacobian
    (m per rad of joint motion in its stiffest direction; 0 at a singular pose such as the arm stretched out),
    (num_envs,)."""
    return torch.linalg.svdvals(env.palm_jacobians()[:, :3])[:, -1]


def hand_closure(env: GraspEnv, lines: list[tuple[torch.Tensor, torch.Tensor]]) -> torch.Tensor:
    """How far each env's fingers have closed: the actuated hand joints projected on ``closure_lines`` (0 open,
    1 the closed power grasp), (num_envs,)."""
    out = []
    for g, (q_open, axis) in zip(env.groups, lines):
        q = g.qpos[:, g.hand_qadr][:, g.driven_idx]
        out.append((q - q_open) @ axis / axis.dot(axis).clamp_min(1e-9))
    return torch.cat(out)


def lift_targets(env: GraspEnv, rise: torch.Tensor) -> torch.Tensor:
    """Normalised arm actions that raise each env's palm by ``rise`` (m) with its orientation kept (IK from each
    env's current joint positions), (num_envs, 6)."""
    out = torch.zeros(env.num_envs, NUM_ARM)
    rise = rise.cpu()
    for i, g in enumerate(env.groups):
        m, d = g.mjm, mujoco.MjData(g.mjm)
        normal = np.asarray(g.hand.retarget.palm_normal)
        qpos, arm_qadr, start = g.qpos.cpu().numpy(), g.arm_qadr.cpu().numpy(), env.slices[i].start
        for j in range(g.num_envs):
            d.qpos[:] = qpos[j]
            mujoco.mj_kinematics(m, d)
            target = d.site_xpos[g.palm_site] + [0.0, 0.0, float(rise[start + j])]
            facing = d.site_xmat[g.palm_site].reshape(3, 3) @ normal
            # no pull towards the zero pose: it would leave a residual of up to a centimetre here
            reach(m, d, g.info.palm_site, target, axis=normal, axis_target=facing, rest_weight=0.0)
            out[start + j] = torch.tensor(d.qpos[arm_qadr], dtype=torch.float32)
        out[env.slices[i]] = unscale_from_limits(out[env.slices[i]], g.arm_lo.cpu(), g.arm_hi.cpu())
    return out.clamp(-1, 1).to(env.device)


class ScriptedFinish:
    """From ``step`` on, the actions of every env: close the hand where the policy left it, then lift."""

    def __init__(self, env: GraspEnv, step: int):
        self.env, self.step = env, step
        self.closed = grasp_hand_actions(env)["closed"].to(env.device)
        self.hold = self.lift = None

    def actions(self, t: int, policy_actions: torch.Tensor) -> torch.Tensor:
        env = self.env
        if t <= self.step:
            return policy_actions
        if self.hold is None:  # the arm's current (smoothed) targets, and the lift from there
            self.hold = torch.cat([unscale_from_limits(env.targets[i][:, :NUM_ARM], g.arm_lo, g.arm_hi)
                                   for i, g in enumerate(env.groups)]).clamp(-1, 1)
            self.lift = lift_targets(env, (env.cfg.reward.goal_height - env.state()["height"]).clamp_min(0.0))
        a = torch.zeros_like(policy_actions)
        a[:, NUM_ARM:] = self.closed
        k = t - self.step - CLOSE_STEPS
        w = 0.0 if k <= 0 else min(1.0, 2.0 * k / LIFT_STEPS)
        a[:, :NUM_ARM] = env.arm_actions_for((1 - w) * self.hold + w * self.lift)
        return a


def rollout_approach(env: GraspEnv, policy, steps: int, pose_step: int, finish_step: int | None = None
                     ) -> dict[str, dict]:
    """Per hand, the approach statistics of one deterministic rollout of ``steps`` control steps (with
    ``finish_step``: the script finishes from there, and success and the highest H after it are added)."""
    n = env.num_envs
    min_tip = torch.full((n,), float("inf"), device=env.device)
    min_palm, highest = min_tip.clone(), torch.zeros(n, device=env.device)
    near_steps, closure_near = torch.zeros(n, device=env.device), torch.zeros(n, device=env.device)
    max_closure = torch.full((n,), -float("inf"), device=env.device)
    alive = torch.ones(n, dtype=torch.bool, device=env.device)
    pose = None
    succeeded, finish_highest = torch.zeros(n, dtype=torch.bool, device=env.device), torch.zeros(n, device=env.device)
    finish = ScriptedFinish(env, finish_step) if finish_step is not None else None
    lines = closure_lines(env)
    env.reset(torch.arange(n, device=env.device))
    obs, s = env.get_observations(), env.state()
    sigma_start = palm_reach_sigma(env)
    for t in range(1, steps + 1):
        with torch.no_grad():
            actions = policy(obs)
            if finish is not None:
                actions = finish.actions(t, actions)
            height_before = s["height"]
            obs, _, done, extras = env.step(actions)
        s = env.state()
        if finish is not None and t > finish_step:
            reached = torch.where(done, height_before, s["height"])  # a finished env's state is already reset
            finish_highest = torch.where(alive, torch.maximum(finish_highest, reached), finish_highest)
            succeeded |= alive & extras["success"]
        min_tip = torch.where(alive, torch.minimum(min_tip, s["tip_dist"]), min_tip)
        min_palm = torch.where(alive, torch.minimum(min_palm, s["palm_dist"]), min_palm)
        highest = torch.where(alive, torch.maximum(highest, s["height"]), highest)
        near = (alive & near_object(s["tip_dist"], s["palm_dist"], env.cfg.reward)).float()
        closure = hand_closure(env, lines)
        near_steps += near
        closure_near += near * closure
        max_closure = torch.where(alive, torch.maximum(max_closure, closure), max_closure)
        if t == pose_step:
            pose = (s["palm"] - s["object_point"], palm_normals(env)[:, 2], closure, alive.clone(),
                    palm_reach_sigma(env))
        alive &= ~done
    out = {}
    for h, sl in env.envs_per_hand.items():
        r = {"min_tip_dist": round(float(min_tip[sl].mean()), 3), "min_palm_dist": round(float(min_palm[sl].mean()), 3),
             "near_steps": round(float(near_steps[sl].mean()), 1),
             "highest_height": round(float(highest[sl].mean()), 3),
             "highest_height_best": round(float(highest[sl].max()), 3),
             "max_closure": round(float(max_closure[sl].mean()), 3),
             "palm_reach_sigma_at_start": round(float(sigma_start[sl].mean()), 4)}
        if bool((near_steps[sl] > 0).any()):
            m = near_steps[sl] > 0
            r["mean_closure_while_near"] = round(float((closure_near[sl][m] / near_steps[sl][m]).mean()), 3)
        if pose is not None and bool(pose[3][sl].any()):
            m = pose[3][sl]
            r["palm_offset_at_pose_step"] = [round(float(x), 3) for x in pose[0][sl][m].mean(0)]
            r["palm_normal_z_at_pose_step"] = round(float(pose[1][sl][m].mean()), 3)
            r["closure_at_pose_step"] = round(float(pose[2][sl][m].mean()), 3)
            r["palm_reach_sigma_at_pose_step"] = round(float(pose[4][sl][m].mean()), 4)
        if finish is not None:
            r["finish_success"] = round(float(succeeded[sl].float().mean()), 3)
            r["finish_highest_height"] = round(float(finish_highest[sl].mean()), 3)
            r["finish_highest_height_best"] = round(float(finish_highest[sl].max()), 3)
        out[h] = r
    return out


def check_finish_step(steps: int, pose_step: int, finish_step: int | None) -> None:
    """A ValueError unless ``pose_step`` lies in the rollout and a scripted finish from ``finish_step`` fits in."""
    if not 1 <= pose_step <= steps:
        raise ValueError(f"--pose-step {pose_step} must be in [1, --steps {steps}]")
    if finish_step is not None and not 0 <= finish_step <= steps - CLOSE_STEPS - LIFT_STEPS:
        raise ValueError(f"--script-finish {finish_step} must be in [0, --steps - {CLOSE_STEPS + LIFT_STEPS} = "
                         f"{steps - CLOSE_STEPS - LIFT_STEPS}] so the close and the lift fit in")


def approach_report(s: RolloutSettings, run: Rollout, pose_step: int = 100, finish_step: int | None = None,
                    start_stages: tuple[str, ...] | None = None) -> dict:
    """Roll ``run`` out (:func:`rollout_approach`) and write an ``approach_report`` result; ``start_stages``: the
    captured stages ``run``'s env starts from (None: the rest pose). Returns its metrics."""
    t0 = time.time()
    per_hand = rollout_approach(run.env, run.policy, s.steps, pose_step, finish_step)
    return report_per_hand("approach_report", s, run, per_hand, t0, pose_step=pose_step,
                           from_start_states=start_stages is not None, script_finish=finish_step,
                           start_state_stages=None if start_stages is None else list(start_stages),
                           finish_phases={"close_steps": CLOSE_STEPS, "lift_steps": LIFT_STEPS},
                           success_steps=int(run.env.success_steps))
