"""The README's first command (``crossdex demo``, ``make demo``): one hand on the arm lifts the mug on the CPU,
drawn as a strip: a trained teacher of the object from the rest pose, or without one the scripted top-down power
grasp of ``crossdex grasp-check``, in one MuJoCo Warp world; a ``demo`` result JSON and the strip as a PNG.
"""

from __future__ import annotations

import time
from pathlib import Path

import crossdex  # noqa: F401  (first: it picks the headless GL backend before mujoco is imported)
import mujoco
import numpy as np
import torch

from crossdex.envs import GraspEnv, load_env_cfg
from crossdex.errors import ConfigError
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
    from crossdex.rl.checkpoint_eval import policy_from_checkpoint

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


def demo_policy(policy: str, obj: str) -> Path | None:
    """The teacher file ``policy`` names: ``auto`` the object's teacher in models/ (None if there is none),
    ``scripted`` None (the scripted grasp), else the path, which must exist."""
    path = shipped_teacher(obj) if policy == "auto" else None if policy == "scripted" else Path(policy)
    if path is not None and not path.is_file():
        raise ConfigError(f"--policy {path}: no such file (give a teacher checkpoint, 'scripted' or 'auto')")
    return path


def run_demo(hand: str, obj: str, policy: str = "auto", steps: int = 300, frames: int = 5,
             image: Path | None = None, out_dir: Path | None = None) -> dict:
    """Drive ``hand`` on ``obj`` (``policy``: see :func:`demo_policy`; ``steps``: a policy's control steps), save the
    ``frames`` views to ``image`` and write the ``demo`` result to ``out_dir``; returns its metrics."""
    image = image or output_dir("img", "demo.png")
    teacher = demo_policy(policy, obj)
    t0 = time.time()
    pieces = decompose(obj)
    print(f"{obj}: {len(pieces.paths)} convex pieces ({'cached' if pieces.cached else f'{pieces.seconds:.0f} s'})")
    print(f"{hand} on the arm, driven by {teacher or 'the scripted grasp'} (MuJoCo Warp compiles its kernels on "
          "first use: a minute or two)")
    if teacher is None:
        env, watch, metrics = scripted_demo(hand, obj, frames)
    else:
        env, watch, metrics = policy_demo(hand, obj, teacher, steps, frames)
    try:
        saved = save_png(watch.strip(), image)
    except Exception as exc:  # no OpenGL here: the rollout and its result still stand
        print(f"image skipped, offscreen rendering failed: {type(exc).__name__}: {exc}")
        saved = None
    metrics |= {"hand": hand, "object": obj, "convex_pieces": len(pieces.paths),
                "retarget": type(env.retargeters[0]).__name__, "image": None if saved is None else str(saved)}
    path = write_result("demo", f"{hand}-{obj}", metrics, {"device": "cpu", "policy": policy},
                        device="cpu", wall_s=time.time() - t0, out_dir=out_dir)
    print(f"{'lifted' if metrics['lifted'] else 'not lifted'}: {metrics['longest_lift_steps']} lifted steps in a row "
          f"(a success takes {CRITERION_STEPS}), highest centre of mass {metrics['highest_com_z']} m, "
          f"{metrics['env_steps_per_s']} control steps/s\nresult: {path}\nimage: {saved}")
    return metrics
