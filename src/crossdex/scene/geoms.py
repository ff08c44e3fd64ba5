"""What every part of a scene agrees on about its geoms: the collision bits (who collides with whom), the geom
groups (drawn or colliding), the object body's name and the contact parameters of every colliding geom."""

from __future__ import annotations

import mujoco

from crossdex.scene.config import SceneCfg

BIT_HAND, BIT_OBJECT, BIT_TABLE = 1, 2, 4
GROUP_VISUAL, GROUP_COLLISION = 2, 3
OBJECT_BODY = "object"


def set_contact_params(geom: mujoco.MjsGeom, cfg: SceneCfg) -> None:
    """Friction, condim and contact softness shared by every colliding geom."""
    geom.condim, geom.friction = 3, cfg.friction
    geom.solref, geom.solimp = cfg.contact_solref, cfg.contact_solimp
