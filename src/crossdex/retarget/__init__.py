"""Human hand pose -> robot hand joints: frames, objectives, SQP/OSQP optimizer, per-hand network.

See ``docs/retargeting.md``. Main entry points:

* :class:`RetargetOptimizer` (``optimizer.py``): poses or fingertip targets -> joints (offline labels);
* :func:`load_retarget_net` (``network.py``): the trained ``RetargetNet`` used by the environments, built here
  (the build cache) or shipped (``models/retarget``); :func:`find_retarget_net` says which file and why;
* :func:`train_nets` (``training.py``, ``crossdex retarget --hand <hand>``, ``make retarget HAND=...``): label +
  train; ``--publish`` ships the cache's nets in ``models/retarget`` (``publish.py``).
"""

from crossdex.retarget.frames import (
    PalmFrameKinematics,
    human_targets,
    human_to_robot_rotation,
    measure_alignment,
    palm_kinematics,
    rotation_from_axes,
)
from crossdex.retarget.objectives import (
    OBJECTIVES,
    DexPilotObjective,
    PositionObjective,
    VectorObjective,
    make_objective,
)
from crossdex.retarget.optimizer import SOLVERS, OptimizerCfg, RetargetOptimizer, RetargetResult
from crossdex.retarget.dataset import RetargetData, build_dataset, label_poses, sample_poses
from crossdex.retarget.network import (
    NetChoice,
    RetargetNet,
    find_retarget_net,
    fingertip_error_mm,
    inputs_fingerprint,
    load_retarget_net,
    net_inputs,
    net_paths,
    save_retarget_net,
    shipped_paths,
    train_retarget_net,
)

__all__ = [
    "OBJECTIVES",
    "SOLVERS",
    "DexPilotObjective",
    "NetChoice",
    "OptimizerCfg",
    "PalmFrameKinematics",
    "PositionObjective",
    "RetargetData",
    "RetargetNet",
    "RetargetOptimizer",
    "RetargetResult",
    "VectorObjective",
    "build_dataset",
    "find_retarget_net",
    "fingertip_error_mm",
    "human_targets",
    "human_to_robot_rotation",
    "inputs_fingerprint",
    "label_poses",
    "load_retarget_net",
    "make_objective",
    "measure_alignment",
    "net_inputs",
    "net_paths",
    "palm_kinematics",
    "rotation_from_axes",
    "sample_poses",
    "save_retarget_net",
    "shipped_paths",
    "train_retarget_net",
]
