# Scene and simulation settings shared by every hand (crossdex.scene.SceneCfg).
# Control runs at 60 Hz; physics runs `substeps` steps of `timestep` per control step.
control_dt: 0.016666666666666666   # 1/60 s, as in the paper
substeps: 4                         # physics timestep = control_dt / substeps = 1/240 s
integrator: implicitfast            # implicit in joint damping; cheap on MuJoCo Warp
cone: pyramidal                     # cheaper than elliptic on MuJoCo Warp, fine for grasping
solver_iterations: 20
ls_iterations: 10
# Robot placement (CrossDex: arm base on a vertical side panel, pointing across the table).
arm_base_pos: [-0.5, 0.0, 0.82]
arm_base_quat: [0.0, 0.7071067811865476, 0.0, 0.7071067811865476]   # wxyz: Rz(pi) * Ry(-pi/2), base z -> world +x
table_size: [1.0, 1.5, 0.3]         # full extents; top at z = 0.3 m as in the paper
object_pos: [0.0, 0.0, 0.3]         # object frame origin (its base) at the table centre
# Drives (CrossDex values: arm stiffness 1000 / damping 20, hand stiffness 3 / damping 0.5).
arm_kp: 1000.0
arm_damping: 20.0
arm_armature: 0.1
arm_force_limit: 60.0
hand_kp: 3.0
hand_damping: 0.1
hand_armature: 0.001
hand_force_limit: 1.0               # N m; keeps finger impacts gentle (penetration < 5 mm)
robot_gravity_compensation: false   # true: arm and hand bodies feel no gravity (MuJoCo gravcomp), as the
                                    # official code's disable_gravity; false: the drives hold them (sag ~1 cm at rest)
enforce_couplings: true             # coupled joints follow their drivers (false: independent, as in CrossDex)
hand_self_collision: false
hand_table_collision: true
arm_collision: false               # arm links collide with table and object
hand_collision: mesh                # mesh: convex hulls of the hand's link meshes; primitive: a box (rigid palm links)
                                    # or capsule (jointed finger links) fitted to each mesh (cheaper collisions)
maxhullvert: 32                     # cap on convex-hull vertices of mesh collision geoms
friction: [2.0, 0.005, 0.0001]      # sliding, torsional, rolling; 2.0: a lifted grasp holds (docs/findings.md)
contact_solref: [0.01, 1.0]          # stiffer than MuJoCo's default 0.02 (>= 2 * timestep)
contact_solimp: [0.95, 0.99, 0.001, 0.5, 2.0]
# MuJoCo Warp buffers, per world (see docs/scene.md).
nconmax: 96
njmax: 400
stream_per_model: false             # CUDA only: one stream per hand model so the hands' kernels overlap
step_graph: false                   # CUDA only: the whole env step (actions, physics, reward, resets, observations)
                                    # replayed from one CUDA graph instead of ~600 launches (crossdex.sim.step_graph)
compile_workers: -1                 # threads that compile every hand's kernels together before the first step
                                    # (-1: one per core; 0: each module when its first kernel launches, one by one)
