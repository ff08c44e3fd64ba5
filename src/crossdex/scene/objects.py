"""Put the grasped object into a scene: a YCB object (convex pieces) or a primitive test box."""

from __future__ import annotations

import mujoco

from crossdex.scene.config import SceneCfg
from crossdex.scene.geoms import (BIT_HAND, BIT_OBJECT, BIT_TABLE, GROUP_COLLISION, GROUP_VISUAL, OBJECT_BODY,
                                  set_contact_params)

BOX_HALF_SIZE = 0.03  # "box": a 6 cm cube of 0.1 kg, for tests and benchmarks
BOX_MASS = 0.1


def _add_box(spec: mujoco.MjSpec, cfg: SceneCfg) -> mujoco.MjsBody:
    # Like the YCB meshes, the body frame sits at the object's base (its height is the paper's H).
    body = spec.worldbody.add_body(name=OBJECT_BODY, pos=list(cfg.object_pos))
    body.add_freejoint(name="object_free")
    body.add_geom(name="object_box", type=mujoco.mjtGeom.mjGEOM_BOX, size=[BOX_HALF_SIZE] * 3,
                  pos=[0, 0, BOX_HALF_SIZE], mass=BOX_MASS, rgba=[0.85, 0.3, 0.25, 1])
    return body


def add_scene_object(spec: mujoco.MjSpec, obj: str, cfg: SceneCfg) -> mujoco.MjsBody:
    """Add body ``object`` (free joint) and give its collision geoms the object collision role."""
    if obj == "box":
        body = _add_box(spec, cfg)
    else:
        from crossdex.objects.mjcf import add_object_body

        body = add_object_body(spec, obj, pos=cfg.object_pos, body_name=OBJECT_BODY)
    for geom in body.geoms:
        if geom.contype == 0 and geom.conaffinity == 0:
            geom.group = GROUP_VISUAL
        else:
            geom.contype, geom.conaffinity = BIT_OBJECT, BIT_HAND | BIT_TABLE
            set_contact_params(geom, cfg)
            geom.group = GROUP_COLLISION if obj != "box" else GROUP_VISUAL
    return body
