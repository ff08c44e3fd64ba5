"""Scene and simulation settings (``cfg/scene.yaml``)."""

from __future__ import annotations

from dataclasses import dataclass

from crossdex.config import check_choice, from_dict, read_yaml
from crossdex.errors import ConfigError
from crossdex.paths import CFG_DIR

# Scene settings of how fast a run goes on its device, not of the physics: a checkpoint does not keep them, so a run
# trained with them on a GPU evaluates on the CPU and a resume may turn them on or off; result tables do not name
# them as a training aid either.
RUN_SCENE_KEYS = ("stream_per_model", "step_graph", "compile_workers")

INTEGRATORS = ("euler", "implicit", "implicitfast", "rk4")
CONES = ("pyramidal", "elliptic")
HAND_COLLISIONS = ("mesh", "primitive")


@dataclass(frozen=True)
class SceneCfg:
    control_dt: float = 1.0 / 60.0
    substeps: int = 4
    integrator: str = "implicitfast"
    cone: str = "pyramidal"
    solver_iterations: int = 20
    ls_iterations: int = 10
    arm_base_pos: tuple[float, float, float] = (-0.5, 0.0, 0.82)
    arm_base_quat: tuple[float, float, float, float] = (0.0, 0.7071067811865476, 0.0, 0.7071067811865476)
    table_size: tuple[float, float, float] = (1.0, 1.5, 0.3)
    object_pos: tuple[float, float, float] = (0.0, 0.0, 0.3)
    arm_kp: float = 1000.0
    arm_damping: float = 20.0
    arm_armature: float = 0.1
    arm_force_limit: float = 60.0
    hand_kp: float = 3.0
    hand_damping: float = 0.1
    hand_armature: float = 0.001
    hand_force_limit: float = 1.0
    robot_gravity_compensation: bool = False  # gravcomp on every arm and hand body (official: no gravity)
    enforce_couplings: bool = True
    hand_self_collision: bool = False
    hand_table_collision: bool = True
    arm_collision: bool = False
    hand_collision: str = "mesh"  # mesh: convex hulls of the link meshes; primitive: boxes and capsules fitted
    maxhullvert: int = 32
    friction: tuple[float, float, float] = (2.0, 0.005, 0.0001)  # every colliding geom; MuJoCo takes the larger
    contact_solref: tuple[float, float] = (0.01, 1.0)
    contact_solimp: tuple[float, float, float, float, float] = (0.95, 0.99, 0.001, 0.5, 2.0)
    nconmax: int = 96
    njmax: int = 400
    stream_per_model: bool = False  # CUDA: each hand's model on its own stream, so their kernels overlap
    step_graph: bool = False  # CUDA: the whole env step captured into one CUDA graph (crossdex.sim.step_graph)
    compile_workers: int = -1  # threads compiling every hand's kernels before the first step (-1: one per core;
    # 0: each kernel module when first launched; crossdex.sim.precompile)

    def __post_init__(self) -> None:
        for key, valid in (("integrator", INTEGRATORS), ("cone", CONES), ("hand_collision", HAND_COLLISIONS)):
            check_choice(f"scene {key}", getattr(self, key), valid)
        if self.contact_solref[0] < 2 * self.timestep:
            raise ConfigError(f"scene contact_solref time constant {self.contact_solref[0]} must be >= 2 * timestep "
                              f"({2 * self.timestep:.4f}) for a stable contact")
        if self.substeps < 1:
            raise ConfigError(f"scene substeps must be >= 1, got {self.substeps}")

    @property
    def timestep(self) -> float:
        return self.control_dt / self.substeps

    @property
    def table_top(self) -> float:
        return self.table_size[2]


def load_scene_cfg(**overrides: object) -> SceneCfg:
    """``cfg/scene.yaml`` with keyword overrides (unknown keys raise :class:`ConfigError`)."""
    data = read_yaml(CFG_DIR / "scene.yaml")
    data.update(overrides)
    return from_dict(SceneCfg, data, where="cfg/scene.yaml")
