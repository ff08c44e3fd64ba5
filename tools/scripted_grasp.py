"""Can each hand lift this object at all? A scripted power grasp (top-down or side), lifted into the success band.

Runs ``crossdex.grasps.scripted`` (IK waypoints for the arm, GRAB's first eigengrasp from open to closed through
the hand's trained retarget network) in the training env, one env per set-back, and lifts the palm so that a held
object's centre of mass would reach the success height. Writes ``docs/results/scripted_grasp-<object>-<date>.json``
(per hand and set-back: highest and final centre-of-mass height, success, the step an episode ended). A hand that
cannot lift the object this way may still learn another grasp; one that can shows the task is physically possible
with the scene's drives, friction and force limits. ``--action-noise S --copies N`` adds a PPO policy's exploration
noise to the script's actions, N envs per set-back: can a policy whose mean is this grasp see a success?

    python tools/scripted_grasp.py --object 025_mug --hands shadow,allegro,svh,ability
    python tools/scripted_grasp.py --object 025_mug --set-backs 0.04,0.06 --copies 4 --action-noise 0.8
    python tools/scripted_grasp.py --object 006_mustard_bottle --approach side --set-backs 0.03 --lift-extra 0.12
    python tools/scripted_grasp.py --object 031_spoon --hand-pose pinch --set-backs 0.0,0.02 --grasp-height 0.005
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import crossdex  # noqa: F401  (first: it picks the headless GL backend before mujoco is imported)
import torch
from crossdex.envs import GraspEnv, load_env_cfg
from crossdex.envs.grasp_env import NUM_ARM
from crossdex.errors import run_command
from crossdex.grasps.scripted import add_grasp_cli_args, grasp_cli_inputs, lift_script, run_scripted_grasp
from crossdex.results import write_result

def step_list(text: str) -> tuple[int, ...]:
    """``--contacts-at``: comma-separated control steps."""
    try:
        return tuple(int(s) for s in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: give comma-separated control steps, e.g. 479,560") from None


def contact_line(c: dict) -> str:
    """One line of an :func:`object_contacts` report."""
    return (f"COM {c['com_z']:.3f} m, {c['hand_bodies_touching']} hand bodies touching, normal "
            f"{c['hand_normal_n']:.2f} N, tangential {c['hand_tangential_n']:.2f} N, friction available "
            f"{c['friction_available_n']:.2f} N, weight {c['weight_n']:.2f} N, drives saturated "
            f"{c['drives_saturated']}/{len(c['drive_force_use'])}")


def main(argv: list[str] | None = None) -> dict:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    add_grasp_cli_args(p, copies=1)
    p.add_argument("--hold-steps", type=int, default=200,
                   help="control steps of the lift phase: the arm rises over the first half, then holds")
    p.add_argument("--action-noise", type=float, default=0.0,
                   help="std of Gaussian noise added to every normalised action (a PPO policy's exploration)")
    p.add_argument("--noise-on", choices=("all", "arm", "hand"), default="all",
                   help="which actions get the noise: all, the 6 arm targets, or the hand's")
    p.add_argument("--seed", type=int, default=0, help="of the action noise")
    p.add_argument("--lift-extra", type=float, default=0.0,
                   help="lift the palm this much higher (m), for a grasp in which the object slides down")
    p.add_argument("--grasp-height", type=float, default=None,
                   help="top: the palm's (power) or the pinch point's (pinch) height over the centre of mass when "
                        "the hand closes (m; default 0.05 / 0.0)")
    p.add_argument("--contacts-at", type=step_list, default=(),
                   help="control steps after which to record what holds the object (contacts, forces, drive use), "
                        "comma-separated, e.g. 479,560")
    p.add_argument("--results-dir", type=Path, default=None, help="default docs/results")
    args = p.parse_args(argv)
    t0 = time.time()
    hands, scene_overrides, scene = grasp_cli_inputs(p, args)
    if args.action_noise < 0:
        p.error(f"--action-noise {args.action_noise} must be >= 0")
    set_backs = args.set_backs * args.copies  # env j of a hand uses set_backs[j]
    env = GraspEnv(load_env_cfg(num_envs=len(set_backs) * len(hands), hands=hands, objects=[args.object],
                                device=args.device, reset_arm_noise=0.0, reset_object_xy_noise=0.0,
                                mount_noise_std=0.0, episode_length=1000,
                                allow_standin_retarget=args.allow_standin_retarget), scene=scene)
    com0 = float(env.groups[0].xipos[0, env.groups[0].obj_body, 2])
    goal = env.cfg.reward.goal_height
    script = lift_script(env, args.approach, args.hand_pose, args.grasp_height, args.lift_extra, args.hold_steps)
    print(f"{env}; object centre of mass at {com0:.3f} m, {args.approach} grasp, palm lifted to "
          f"{script.above_com[2]:.3f} m over it")
    noise = torch.full((env.num_actions,), args.action_noise)
    noise[NUM_ARM:] *= args.noise_on != "arm"
    noise[:NUM_ARM] *= args.noise_on != "hand"
    per_hand = run_scripted_grasp(env, set_backs, script, action_noise=noise, seed=args.seed,
                                  contacts_at=args.contacts_at)
    for hand, r in per_hand.items():
        print(f"{hand:>8}: highest COM {r['highest_com_z']} final {r['final_com_z']} success {r['succeeded']}")
        for step, reports in r.get("contacts", {}).items():
            for j, c in enumerate(reports):
                print(f"{hand:>8} env {j} after step {step}: " + ("episode ended" if c is None else contact_line(c)))
    rates = {h: sum(r["succeeded"]) / len(r["succeeded"]) for h, r in per_hand.items()}
    print(f"success rate per hand over {len(set_backs)} envs: {rates}")
    metrics = {"object": args.object, "set_backs": list(args.set_backs), "env_set_backs": list(set_backs),
               "action_noise": args.action_noise, "noise_on": args.noise_on, "success_rate": rates, "start_com_z": round(com0, 4),
               "goal_height": goal, "success_steps": env.cfg.success_steps,
               "per_hand": per_hand, "hand_grasp_set_back": {h.name: script.hand_set_back(h) for h in env.hands},
               "any_set_back_succeeded": {h: any(r["succeeded"]) for h, r in per_hand.items()},
               "buffers": env.buffers.report()}
    config = {"hands": hands, "object": args.object, "device": args.device, "above_com": list(script.above_com),
              "below_top": script.below_top,
              "plan": [list(s) for s in script.plan], "retarget": type(env.retargeters[0]).__name__,
              "approach": args.approach, "hand_pose": args.hand_pose, "lift_extra": args.lift_extra, "copies": args.copies,
              "action_noise": args.action_noise, "noise_on": args.noise_on, "seed": args.seed,
              "contacts_at": list(args.contacts_at), "scene_overrides": scene_overrides}
    path = write_result("scripted_grasp", args.object, metrics, config, device=args.device,
                        wall_s=time.time() - t0, out_dir=args.results_dir)
    print(f"result: {path}")
    return metrics


if __name__ == "__main__":
    run_command(main)
