"""Object bodies for MuJoCo specs: convex-piece collision geoms, one visual mesh, explicit inertia."""

from __future__ import annotations

from collections.abc import Sequence

import mujoco

from crossdex.errors import ConfigError
from crossdex.objects.catalog import DecomposeCfg, MassCfg, MjcfCfg, default_cfg, object_info
from crossdex.objects.decompose import decompose, mass_properties


def _mesh_asset(spec: mujoco.MjSpec, name: str, file: str, maxhullvert: int, scale: float = 1.0) -> str:
    """Add mesh asset ``name`` once per spec (a second object of the same kind reuses it)."""
    if spec.mesh(name) is None:
        spec.add_mesh(name=name, file=file, maxhullvert=maxhullvert, scale=[scale] * 3)
    return name


def scaled_name(name: str, scale: float = 1.0) -> str:
    """Asset prefix of object ``name`` at ``scale``: the name itself at 1, else ``<name>_x<scale>``."""
    return name if scale == 1.0 else f"{name}_x{scale:g}"


def object_mesh_assets(spec: mujoco.MjSpec, name: str, cfg: MjcfCfg | None = None,
                       decompose_cfg: DecomposeCfg | None = None, scale: float = 1.0) -> tuple[list[str], str | None]:
    """Add ``name``'s convex-piece meshes (``<name>_piece_XX``) and, if ``cfg.visual``, its visual mesh
    (``<name>_visual``) to ``spec`` once; return the piece asset names and the visual one (or None). At a
    ``scale`` other than 1 the meshes are sized about the object frame origin and named ``<name>_x<scale>_...``."""
    cfg = default_cfg().mjcf if cfg is None else cfg
    prefix = scaled_name(name, scale)
    pieces = [_mesh_asset(spec, f"{prefix}_piece_{i:02d}", str(path), cfg.maxhullvert, scale)
              for i, path in enumerate(decompose(name, decompose_cfg).paths)]
    visual = (_mesh_asset(spec, f"{prefix}_visual", str(object_info(name).mesh_path), -1, scale)
              if cfg.visual else None)
    return pieces, visual


def set_object_inertia(body: mujoco.MjsBody, name: str, mass_cfg: MassCfg | None = None, scale: float = 1.0) -> None:
    """Give ``body`` object ``name``'s explicit mass, centre of mass and full inertia (:func:`mass_properties`),
    for the object sized by ``scale``."""
    props = mass_properties(name, mass_cfg, scale=scale)
    body.explicitinertial = True
    body.mass = props.mass
    body.ipos = props.com.tolist()
    body.fullinertia = props.fullinertia()


def add_object_body(
    spec_or_body: mujoco.MjSpec | mujoco.MjsBody,
    name: str,
    *,
    pos: Sequence[float] = (0.0, 0.0, 0.0),
    quat: Sequence[float] = (1.0, 0.0, 0.0, 0.0),
    body_name: str | None = None,
    spec: mujoco.MjSpec | None = None,
    free: bool = True,
    cfg: MjcfCfg | None = None,
    decompose_cfg: DecomposeCfg | None = None,
    mass_cfg: MassCfg | None = None,
) -> mujoco.MjsBody:
    """Add YCB object ``name`` as a body (free joint ``<body>_free``) and return it.

    Geoms: ``<body>_col_XX`` per convex piece (mesh ``<name>_piece_XX``; collision group, friction and
    condim from ``cfg``) and ``<body>_visual`` (mesh ``<name>_visual`` = mesh.stl; contype = conaffinity = 0).
    Mass / inertia are explicit (``explicitinertial``), computed by :func:`mass_properties`. The body frame
    is the object frame (base_link: object base at z = 0). Pass an :class:`mujoco.MjSpec` to add the body
    to its world; to use another parent body pass it with ``spec=`` (then ``free`` must be False, since
    MuJoCo allows free joints only on children of the world).
    """
    dflt = default_cfg()
    cfg = dflt.mjcf if cfg is None else cfg
    if isinstance(spec_or_body, mujoco.MjSpec):
        spec, parent = spec_or_body, spec_or_body.worldbody
    else:
        parent = spec_or_body
        if spec is None:
            raise ConfigError("add_object_body: pass spec= with a parent body (mesh assets live in the spec)")
        if free and parent.name != "world":
            raise ConfigError(f"add_object_body: a free joint needs the world as parent, not {parent.name!r}")
    body_name = cfg.body_name if body_name is None else body_name
    pieces, visual = object_mesh_assets(spec, name, cfg, decompose_cfg)

    body = parent.add_body(name=body_name, pos=list(pos), quat=list(quat))
    set_object_inertia(body, name, mass_cfg)
    if free:
        body.add_freejoint(name=f"{body_name}_free")
    for i, mesh in enumerate(pieces):
        body.add_geom(name=f"{body_name}_col_{i:02d}", type=mujoco.mjtGeom.mjGEOM_MESH, meshname=mesh,
                      contype=cfg.contype, conaffinity=cfg.conaffinity, condim=cfg.condim,
                      friction=list(cfg.friction), group=cfg.collision_group, rgba=list(cfg.rgba))
    if visual is not None:
        body.add_geom(name=f"{body_name}_visual", type=mujoco.mjtGeom.mjGEOM_MESH, meshname=visual,
                      contype=0, conaffinity=0, group=cfg.visual_group, rgba=list(cfg.rgba))
    return body


def object_spec(name: str, *, height: float = 0.005, timestep: float = 1 / 240,
                cfg: MjcfCfg | None = None, decompose_cfg: DecomposeCfg | None = None,
                mass_cfg: MassCfg | None = None) -> mujoco.MjSpec:
    """A standalone scene: a ground plane and object ``name`` with its lowest point ``height`` above it."""
    spec = mujoco.MjSpec()
    spec.modelname = f"object_{name}"
    spec.option.timestep = timestep
    spec.worldbody.add_geom(name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[1, 1, 0.05],
                            friction=[1.0, 0.005, 0.0001], rgba=[0.8, 0.8, 0.8, 1])
    spec.worldbody.add_light(name="top", pos=[0, 0, 1.5], dir=[0, 0, -1])
    z0 = height - object_info(name).bbox_min[2]
    add_object_body(spec, name, pos=(0.0, 0.0, z0), cfg=cfg, decompose_cfg=decompose_cfg, mass_cfg=mass_cfg)
    return spec
