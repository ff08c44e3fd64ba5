"""Objects (the asset pack's YCB objects and any added by mesh in the drop-in folder): catalog, convex
decomposition (CoACD), mass / inertia, MuJoCo bodies, surface point clouds.

See docs/objects.md. Heavy dependencies (coacd, torch) are imported only where used.
"""

from crossdex.objects.catalog import (
    OBJECT_SETS,
    DecomposeCfg,
    MassCfg,
    MjcfCfg,
    ObjectInfo,
    ObjectsCfg,
    PointsCfg,
    default_cfg,
    load_mesh,
    load_objects_cfg,
    object_info,
    object_names,
    resolve_objects,
)
from crossdex.objects.decompose import Decomposition, MassProperties, decompose, mass_properties
from crossdex.objects.mjcf import add_object_body, object_spec
from crossdex.objects.pointcloud import sample_points, surface_point_cloud

__all__ = [
    "OBJECT_SETS", "DecomposeCfg", "Decomposition", "MassCfg", "MassProperties", "MjcfCfg", "ObjectInfo",
    "ObjectsCfg", "PointsCfg", "add_object_body", "decompose", "default_cfg", "load_mesh", "load_objects_cfg",
    "mass_properties", "object_info", "object_names", "object_spec", "resolve_objects", "sample_points",
    "surface_point_cloud",
]
