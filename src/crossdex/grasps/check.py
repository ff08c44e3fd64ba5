"""Can each hand lift an object at all? The scripted grasp (top-down or side) in the training env, one env per
set-back, lifted so that a held object's centre of mass would reach the success height (``crossdex grasp-check``).

A hand that cannot lift the object this way may still learn another grasp; one that can shows the task is physically
possible with the scene's drives, friction and force limits. Action noise (a PPO policy's exploration) asks whether
a policy whose mean is this grasp can see a success. The result is a ``scripted_grasp`` JSON (per hand and
set-back: highest and final centre-of-mass height, success, the step an episode ended).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import torch

from crossdex.envs import GraspEnv, load_env_cfg
from crossdex.envs.grasp_env import NUM_ARM
from crossdex.grasps.scripted import lift_script, run_scripted_grasp
from crossdex.results import write_result
from crossdex.scene.config import SceneCfg, load_scene_cfg


@dataclass(frozen=True)
class GraspCheckSettings:
    """One grasp check: object, hands, set-backs and envs per set-back (``copies``), scene, approach and hand pose,
    the lift, the action noise and the steps after which to record what holds the object."""

    object: str = "025_mug"
    hands: list[str] = field(default_factory=lambda: ["shadow"])
    set_backs: tuple[float, ...] = (0.02, 0.04, 0.06)
    copies: int = 1
    device: str = "cpu"
    scene: SceneCfg = field(default_factory=load_scene_cfg)
    scene_overrides: dict[str, Any] = field(default_factory=dict)
    allow_standin_retarget: bool = False
    approach: str = "top"
    hand_pose: str = "power"
    hold_steps: int = 200
    action_noise: float = 0.0
    noise_on: str = "all"  # all, arm or hand
    seed: int = 0
    lift_extra: float = 0.0
    grasp_height: float | None = None
    contacts_at: tuple[int, ...] = ()
    results_dir: Path | None = None


def contact_line(c: dict) -> str:
    """One line of an :func:`~crossdex.grasps.contacts.object_contacts` report."""
    return (f"COM {c['com_z']:.3f} m, {c['hand_bodies_touching']} hand bodies touching, normal "
            f"{c['hand_normal_n']:.2f} N, tangential {c['hand_tangential_n']:.2f} N, friction available "
            f"{c['friction_available_n']:.2f} N, weight {c['weight_n']:.2f} N, drives saturated "
            f"{c['drives_saturated']}/{len(c['drive_force_use'])}")


def grasp_check(s: GraspCheckSettings) -> dict:
    """Run the check, print each hand's outcome, write the result JSON; returns its metrics."""
    t0 = time.time()
    set_backs = s.set_backs * s.copies  # env j of a hand uses set_backs[j]
    env = GraspEnv(load_env_cfg(num_envs=len(set_backs) * len(s.hands), hands=s.hands, objects=[s.object],
                                device=s.device, reset_arm_noise=0.0, reset_object_xy_noise=0.0,
                                mount_noise_std=0.0, episode_length=1000,
                                allow_standin_retarget=s.allow_standin_retarget), scene=s.scene)
    com0 = float(env.groups[0].xipos[0, env.groups[0].obj_body, 2])
    goal = env.cfg.reward.goal_height
    script = lift_script(env, s.approach, s.hand_pose, s.grasp_height, s.lift_extra, s.hold_steps)
    print(f"{env}; object centre of mass at {com0:.3f} m, {s.approach} grasp, palm lifted to "
          f"{script.above_com[2]:.3f} m over it")
    noise = torch.full((env.num_actions,), s.action_noise)
    noise[NUM_ARM:] *= s.noise_on != "arm"
    noise[:NUM_ARM] *= s.noise_on != "hand"
    per_hand = run_scripted_grasp(env, set_backs, script, action_noise=noise, seed=s.seed, contacts_at=s.contacts_at)
    for hand, r in per_hand.items():
        print(f"{hand:>8}: highest COM {r['highest_com_z']} final {r['final_com_z']} success {r['succeeded']}")
        for step, reports in r.get("contacts", {}).items():
            for j, c in enumerate(reports):
                print(f"{hand:>8} env {j} after step {step}: " + ("episode ended" if c is None else contact_line(c)))
    rates = {h: sum(r["succeeded"]) / len(r["succeeded"]) for h, r in per_hand.items()}
    print(f"success rate per hand over {len(set_backs)} envs: {rates}")
    metrics = {"object": s.object, "set_backs": list(s.set_backs), "env_set_backs": list(set_backs),
               "action_noise": s.action_noise, "noise_on": s.noise_on, "success_rate": rates,
               "start_com_z": round(com0, 4), "goal_height": goal, "success_steps": env.cfg.success_steps,
               "per_hand": per_hand, "hand_grasp_set_back": {h.name: script.hand_set_back(h) for h in env.hands},
               "any_set_back_succeeded": {h: any(r["succeeded"]) for h, r in per_hand.items()},
               "buffers": env.buffers.report()}
    config = {"hands": s.hands, "object": s.object, "device": s.device, "above_com": list(script.above_com),
              "below_top": script.below_top,
              "plan": [list(p) for p in script.plan], "retarget": type(env.retargeters[0]).__name__,
              "approach": s.approach, "hand_pose": s.hand_pose, "lift_extra": s.lift_extra, "copies": s.copies,
              "action_noise": s.action_noise, "noise_on": s.noise_on, "seed": s.seed,
              "contacts_at": list(s.contacts_at), "scene_overrides": s.scene_overrides}
    path = write_result("scripted_grasp", s.object, metrics, config, device=s.device,
                        wall_s=time.time() - t0, out_dir=s.results_dir)
    print(f"result: {path}")
    return metrics
