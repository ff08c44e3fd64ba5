"""Offscreen rendering of a scene (MuJoCo's renderer; ``crossdex`` picks EGL on headless machines)."""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np

# A reaching pose that puts the hand over the table centre (arm joints 1..6, radians).
SHOWCASE_ARM_POSE = (0.0, 0.55, 1.0, 0.0, 0.4, 0.0)


_GL_FAILURE: str | None = None  # after one failed GL context, never try again (a second try can abort)


def orbit_camera(lookat: np.ndarray, distance: float, azimuth: float, elevation: float) -> mujoco.MjvCamera:
    """A free camera ``distance`` m from ``lookat``, turned ``azimuth`` degrees about the vertical and ``elevation``
    degrees up (negative: looking down)."""
    cam = mujoco.MjvCamera()
    cam.type = mujoco.mjtCamera.mjCAMERA_FREE
    cam.lookat[:] = lookat
    cam.distance, cam.azimuth, cam.elevation = distance, azimuth, elevation
    return cam


def render_frame(m: mujoco.MjModel, d: mujoco.MjData, camera: str | mujoco.MjvCamera = "overview",
                 size: tuple[int, int] = (480, 640)) -> np.ndarray:
    """An RGB image (H, W, 3) of the current state from a named camera of the model or a free one; visual geoms
    only (groups 0-2).

    Raises :class:`RuntimeError` when no OpenGL context can be made on this machine.
    """
    global _GL_FAILURE
    if _GL_FAILURE is not None:
        raise RuntimeError(f"offscreen rendering unavailable: {_GL_FAILURE}")
    try:
        renderer = mujoco.Renderer(m, *size)
    except Exception as exc:
        _GL_FAILURE = f"{type(exc).__name__}: {exc}"
        raise
    with renderer:
        renderer.update_scene(d, camera=camera)
        return renderer.render()


def save_png(image: np.ndarray, path: Path) -> Path:
    from PIL import Image

    path.parent.mkdir(parents=True, exist_ok=True)
    Image.fromarray(image).save(path)
    return path
