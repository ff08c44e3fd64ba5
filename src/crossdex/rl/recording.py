"""Roll out a policy and record one episode per hand: MCAP for Foxglove, and an image strip.

Each hand's first env is recorded. MCAP topics (JSON messages with a JSON schema): ``/<hand>/state`` with
joint positions, object pose, palm and fingertip positions (world frame), ``/<hand>/action`` and
``/<hand>/reward``. Log times follow simulated time (60 Hz).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Callable

import mujoco
import numpy as np
import torch

from crossdex.envs import GraspEnv

STATE_SCHEMA = {"type": "object", "properties": {
    "joint_positions": {"type": "array", "items": {"type": "number"}},
    "joint_names": {"type": "array", "items": {"type": "string"}},
    "object_position": {"type": "array", "items": {"type": "number"}},
    "object_quaternion_wxyz": {"type": "array", "items": {"type": "number"}},
    "palm_position": {"type": "array", "items": {"type": "number"}},
    "fingertip_positions": {"type": "array", "items": {"type": "array", "items": {"type": "number"}}}}}
VECTOR_SCHEMA = {"type": "object", "properties": {"values": {"type": "array", "items": {"type": "number"}}}}


@torch.no_grad()
def rollout(env: GraspEnv, policy: Callable, steps: int) -> list[dict[str, dict]]:
    """``steps`` steps from a fresh reset; per step and hand the recorded quantities of the hand's first env."""
    with env.rest_pose_starts():
        env.reset(torch.arange(env.num_envs, device=env.device))
        obs = env.get_observations_after_reset()
        frames = []
        for _ in range(steps):
            actions = policy(obs)
            obs, reward, _, _ = env.step(actions)
            frame = {}
            for g, sl, hand in zip(env.groups, env.slices, env.hands):
                frame[hand.name] = {
                    "qpos": g.qpos[0].cpu().numpy().copy(),
                    "joint_positions": g.qpos[0, torch.cat([g.arm_qadr, g.hand_qadr])].tolist(),
                    "joint_names": list(g.info.arm_joints + g.info.hand_joints),
                    "object_position": g.xpos[0, g.obj_body].tolist(),
                    "object_quaternion_wxyz": g.xquat[0, g.obj_body].tolist(),
                    "palm_position": g.site_xpos[0, g.palm_site].tolist(),
                    "fingertip_positions": g.site_xpos[0, g.all_tip_sites].tolist(),
                    "action": actions[sl.start].tolist(),
                    "reward": float(reward[sl.start]),
                }
            frames.append(frame)
        return frames


def write_mcap(frames: list[dict[str, dict]], path: Path, dt: float) -> Path:
    from mcap.writer import Writer

    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "wb") as f:
        writer = Writer(f)
        writer.start(profile="", library="crossdex")
        state_id = writer.register_schema("crossdex.State", "jsonschema", json.dumps(STATE_SCHEMA).encode())
        vec_id = writer.register_schema("crossdex.Vector", "jsonschema", json.dumps(VECTOR_SCHEMA).encode())
        channels = {}
        for hand in frames[0]:
            channels[hand] = (writer.register_channel(f"/{hand}/state", "json", state_id),
                              writer.register_channel(f"/{hand}/action", "json", vec_id),
                              writer.register_channel(f"/{hand}/reward", "json", vec_id))
        for t, frame in enumerate(frames):
            stamp = int(round((t + 1) * dt * 1e9))
            for hand, rec in frame.items():
                state = {k: rec[k] for k in STATE_SCHEMA["properties"]}
                for ch, msg in zip(channels[hand], (state, {"values": rec["action"]}, {"values": [rec["reward"]]})):
                    writer.add_message(ch, log_time=stamp, data=json.dumps(msg).encode(), publish_time=stamp, sequence=t)
        writer.finish()
    return path


def image_strip(env: GraspEnv, frames: list[dict[str, dict]], path: Path, every: int = 60,
                size: tuple[int, int] = (240, 320)) -> Path | None:
    """A grid, one row per hand, of frames every ``every`` steps (MuJoCo's offscreen renderer)."""
    from crossdex.render import render_frame, save_png

    rows = []
    try:
        for g, hand in zip(env.groups, env.hands):
            d = mujoco.MjData(g.mjm)
            body_pos = g.body_pos[0].cpu().numpy()
            g.mjm.body_pos[:] = body_pos  # the recorded world's mount offset
            images = []
            for frame in frames[::every]:
                d.qpos[:] = frame[hand.name]["qpos"]
                mujoco.mj_forward(g.mjm, d)
                images.append(render_frame(g.mjm, d, camera="closeup", size=size))
            rows.append(np.concatenate(images, axis=1))
    except Exception as exc:  # no OpenGL on this machine: the recording itself still stands
        print(f"image strip skipped: {type(exc).__name__}: {exc}")
        return None
    return save_png(np.concatenate(rows, axis=0), path)
