"""The README's first command (``make demo``): one hand on the arm lifts the mug on the CPU, drawn as a strip.

1. convex-decomposes the object with CoACD (cached) and compiles the hand's scene;
2. drives one MuJoCo Warp world on device "cpu": with a trained teacher of the object (``--policy PATH``, or by
   default the one ``models/manifest.json`` lists for it) that policy from the rest pose; without one the scripted
   top-down power grasp of ``make grasp-check`` (IK waypoints for the arm, GRAB's first eigengrasp from open to closed
   through the hand's shipped retarget network, then a lift to the goal height);
3. writes ``runs/results/demo-<hand>-<object>-<date>.json`` (what drove the hand, whether the object was lifted, the
   step rate) and ``runs/img/demo.png``, ``--frames`` views of the world side by side
   (``make publish FILES=runs/img/demo.png`` makes it the README's image).
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import crossdex  # noqa: F401  (first: it picks the headless GL backend before mujoco is imported)
import mujoco
import numpy as np
import torch

from crossdex.envs import GraspEnv, load_env_cfg
from crossdex.errors import ConfigError, run_command
from crossdex.grasps.scripted import lift_script, object_com_height, run_scripted_grasp
from crossdex.objects import decompose
from crossdex.paths import output_dir, repo_relative
from crossdex.render import orbit_camera, render_frame, save_png
from crossdex.results import write_result
from crossdex.shipped import shipped_teacher

FRAME_SIZE = (240, 320)  # height, width of one view of the strip
# the view: from the front left of the table, the object, the hand over it and the arm's elbow in frame
CAMERA = {"offset": (-0.1, 0.0, 0.28), "distance": 1.0, "azimuth": -110.0, "elevation": -20.0}
SET_BACK = 0.04  # the scripted palm's set-back (m): the middle of make grasp-check's three
CRITERION_STEPS = 30  # lifted steps in a row that make a success (the paper's rule)
NEVER = 10**6  # the demo's success_steps: its episode goes on after a success


class Watch:
    """After every control step of world 0: a copy of its joint positions at the chosen steps (to draw afterwards),
    its longest run of lifted steps (object in the goal band, hand near it) and the object's highest centre of mass.
    The demo's episodes do not end on success, so the strip goes on to the end of the lift."""

    def __init__(self, env: GraspEnv, steps: set[int]):
        self.env, self.steps, self.qpos = env, steps, {}
        self.longest_lift, self.highest_com_z = 0, -np.inf

    def __call__(self, step: int) -> None:
        if step in self.steps:
            self.qpos[step] = self.env.groups[0].qpos[0].cpu().numpy().copy()
        self.longest_lift = max(self.longest_lift, int(self.env.lift_count[0]))
        self.highest_com_z = max(self.highest_com_z, float(object_com_height(self.env)[0]))

    def metrics(self, driver: str, steps: int, seconds: float) -> dict:
        return {"driver": driver, "steps": steps, "lifted": self.longest_lift >= CRITERION_STEPS,
                "longest_lift_steps": self.longest_lift, "highest_com_z": round(self.highest_com_z, 4),
                "env_steps_per_s": round(steps / seconds, 1), "frame_steps": sorted(self.qpos)}

    def strip(self) -> np.ndarray:
        g = self.env.groups[0]
        d = mujoco.MjData(g.mjm)
        lookat = np.asarray(self.env.scene.object_pos) + CAMERA["offset"]
        camera = orbit_camera(lookat, CAMERA["distance"], CAMERA["azimuth"], CAMERA["elevation"])
        views = []
        for step in sorted(self.qpos):
            d.qpos[:] = self.qpos[step]
            mujoco.mj_forward(g.mjm, d)
            views.append(render_frame(g.mjm, d, camera=camera, size=FRAME_SIZE))
        return np.concatenate(views, axis=1)


def scripted_demo(hand: str, obj: str, frames: int) -> tuple[GraspEnv, Watch, dict]:
    """The scripted grasp in one world; the views at the start and the end of each phase (approach, descend, close,
    lift), thinned to ``frames``."""
    env = GraspEnv(load_env_cfg(num_envs=1, hands=[hand], objects=[obj], device="cpu", reset_arm_noise=0.0,
                                reset_object_xy_noise=0.0, mount_noise_std=0.0, episode_length=1000,
                                success_steps=NEVER))
    script = lift_script(env)
    ends = np.cumsum([steps for *_, steps in script.plan]) - 1
    marks = [0, *ends.tolist()]
    watch = Watch(env, {marks[i] for i in np.linspace(0, len(marks) - 1, min(frames, len(marks))).round().astype(int)})
    t0 = time.time()
    run_scripted_grasp(env, (SET_BACK,), script, after_step=watch)
    return env, watch, watch.metrics("scripted grasp", int(ends[-1]) + 1, time.time() - t0)


def policy_demo(hand: str, obj: str, policy_file: Path, steps: int, frames: int) -> tuple[GraspEnv, Watch, dict]:
    """A trained teacher from the rest pose for ``steps`` control steps (fewer if the object falls), in one world."""
    from crossdex.rl.checkpoint import load_checkpoint
    from crossdex.rl.env_settings import checkpoint_env, env_from_settings, saved_env_settings
    from crossdex.rl.eval_cli import policy_from_checkpoint

    ckpt = load_checkpoint(policy_file)
    settings = saved_env_settings(checkpoint_env(ckpt, policy_file))
    env = env_from_settings(settings, num_envs=1, hands=[hand], objects=[obj], device="cpu", seed=0,
                            success_steps=NEVER)
    policy = policy_from_checkpoint(ckpt, env, "cpu")
    steps = min(steps, env.max_episode_length - 1)  # its last step times the episode out (and resets the world)
    watch = Watch(env, set(np.linspace(0, steps - 1, frames).round().astype(int).tolist()))
    t0, step = time.time(), 0
    with torch.no_grad(), env.rest_pose_starts():
        env.reset(torch.arange(1))
        obs = env.get_observations_after_reset()
        for step in range(steps):
            obs, _, done, _ = env.step(policy(obs))
            if done[0]:  # fell, or the episode's time ran out: the world has been reset
                break
            watch(step)
    return env, watch, watch.metrics(repo_relative(policy_file), step + 1, time.time() - t0)


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--hand", default="shadow")
    p.add_argument("--object", default="025_mug")
    p.add_argument("--policy", default="auto",
                   help="auto: the object's teacher in models/ if there is one, else the scripted grasp; 'scripted'; "
                        "or a teacher checkpoint or models/ file")
    p.add_argument("--steps", type=int, default=300, help="control steps of a policy's rollout")
    p.add_argument("--frames", type=int, default=5, help="views in the strip")
    p.add_argument("--image", type=Path, default=output_dir("img", "demo.png"))
    p.add_argument("--out-dir", type=Path, default=None, help="where the result JSON goes (default runs/results)")
    args = p.parse_args(argv)
    if args.frames < 1 or args.steps < 1:
        p.error(f"--frames {args.frames} and --steps {args.steps} must be at least 1")
    policy = shipped_teacher(args.object) if args.policy == "auto" else None if args.policy == "scripted" \
        else Path(args.policy)
    if policy is not None and not policy.is_file():
        raise ConfigError(f"--policy {policy}: no such file (give a teacher checkpoint, 'scripted' or 'auto')")
    t0 = time.time()
    pieces = decompose(args.object)
    print(f"{args.object}: {len(pieces.paths)} convex pieces ({'cached' if pieces.cached else f'{pieces.seconds:.0f} s'})")
    print(f"{args.hand} on the arm, driven by {policy or 'the scripted grasp'} (MuJoCo Warp compiles its kernels on "
          "first use: a minute or two)")
    if policy is None:
        env, watch, metrics = scripted_demo(args.hand, args.object, args.frames)
    else:
        env, watch, metrics = policy_demo(args.hand, args.object, policy, args.steps, args.frames)
    try:
        image = save_png(watch.strip(), args.image)
    except Exception as exc:  # no OpenGL here: the rollout and its result still stand
        print(f"image skipped, offscreen rendering failed: {type(exc).__name__}: {exc}")
        image = None
    metrics |= {"hand": args.hand, "object": args.object, "convex_pieces": len(pieces.paths),
                "retarget": type(env.retargeters[0]).__name__,
                "image": None if image is None else str(image)}
    path = write_result("demo", f"{args.hand}-{args.object}", metrics, {"device": "cpu", "policy": args.policy},
                        device="cpu", wall_s=time.time() - t0, out_dir=args.out_dir)
    print(f"{'lifted' if metrics['lifted'] else 'not lifted'}: {metrics['longest_lift_steps']} lifted steps in a row "
          f"(a success takes {CRITERION_STEPS}), highest centre of mass {metrics['highest_com_z']} m, "
          f"{metrics['env_steps_per_s']} control steps/s\nresult: {path}\nimage: {image}")


if __name__ == "__main__":
    run_command(main)
