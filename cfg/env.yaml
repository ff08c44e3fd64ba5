# The cross-embodiment grasp environment (crossdex.envs.GraspEnvCfg). Scene/physics settings: cfg/scene.yaml.
num_envs: 8192
hands: train                             # the registry's training hands (split: train in cfg/hands/); envs are split over them in equal shares
objects: [025_mug]                       # one object (teacher) or several: worlds split per hand (per-world variants)
device: cpu                              # "cpu" or "cuda:N"; torch and MuJoCo Warp share it
seed: 0
episode_length: 300                      # control steps (60 Hz)
action_mode: eigengrasp                  # eigengrasp: 6 arm + k coefficients; raw: 6 arm + padded hand joints
num_eigengrasps: 9                       # k (GRAB eigengrasps; 1, 3, 9, 18, 36, 45)
retarget_objective: dexpilot             # which trained retarget network to load (cache/retarget/<hand>)
allow_standin_retarget: false            # true: fall back to a linear stand-in when no network exists (tests)
action_moving_average: 0.1               # targets = a * new + (1 - a) * previous, arm and hand (official CrossDex: 0.1)
arm_action: absolute                     # absolute: arm targets scaled to the joint limits (paper); delta: each step
                                         # adds arm_delta_scale * a to the arm targets (no smoothing; docs/findings.md);
                                         # cartesian: a is a palm twist in the arm base frame, through damped least
                                         # squares to joint steps (no smoothing; crossdex.envs.arm_control)
arm_delta_scale: 0.05                    # rad per control step at arm action 1 (arm_action: delta); the largest
                                         # joint step per control step (cartesian)
arm_linear_scale: 0.01                   # m per control step of the palm at arm action 1 (arm_action: cartesian)
arm_angular_scale: 0.05                  # rad per control step of the palm at arm action 1 (arm_action: cartesian)
arm_ik_damping: 1.0e-3                   # damping of the least squares (arm_action: cartesian)
obs_hand_dof: false                      # add hand joint positions, padded to the largest hand (baselines)
obs_embodiment_label: false              # add a one-hot hand label over cfg/hands (MT-Raw-OA/-O)
obs_mount_offset: false                  # add the sampled mount offset (ablation)
student_obs: false                       # also compute the `student` group (object point cloud)
num_points: 512                          # point cloud size for the student, from the cached 4096
resample_points_every: 32                # steps between point resampling
obs_clip: 5.0
log_every: 8                             # steps between the per-hand episode statistics in the step info
                                         # (Success/<hand>, ...: means over the episodes ended since; one host
                                         # sync each; rsl-rl: 8 steps per iteration)
success_steps: 60                        # lifted steps that count as success (30 in evaluation)
success_rule: consecutive                # consecutive: success_steps lifted steps in a row (the paper's text);
                                         # cumulative: they add up over the episode (official code, training);
                                         # forced_lift: from the first lifted step the arm and hand targets are
                                         # frozen for success_steps steps, then the hand must still be near the
                                         # object (official code's test); docs/environment.md
fall_height: 0.2                         # object base below this height -> terminated (table top 0.3)
arm_rest_pose: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]  # rad, the arm's start before its noise (zero: the official
                                         # code, arm stretched and near-singular for the palm; [0, 0, 0.8, 0, 0, 0]
                                         # bends the elbow, palm over the table: docs/findings.md)
reset_arm_noise: 0.2                     # rad, uniform, around arm_rest_pose
reset_arm_noise_unit: rad                # rad: uniform within +-reset_arm_noise rad; range: each joint uniform
                                         # in reset_arm_noise x [lower, upper] of its limits (official CrossDex code,
                                         # resetDofPosRandomInterval 0.2: up to +-0.45-1.26 rad on the RM65)
reset_hand_noise: 0.0                    # fraction of each hand joint's limits: the hand starts at rest + noise x
                                         # ([lower, upper] - rest), uniform (official code: 0.2, like the arm's range)
reset_object_xy_noise: 0.01              # m, uniform
mount_noise_std: 0.01                    # m per axis, Gaussian, resampled at every reset
friction_range: null                     # e.g. [0.7, 1.3]: per-world scaling of object friction
mass_range: null                         # e.g. [0.5, 2.0]: per-world scaling of object mass and inertia
object_scales: null                      # e.g. [0.9, 1.0, 1.1]: worlds split over these object sizes (variants)
max_joint_velocity: 100.0                # |qvel| above this marks a world as exploded (it is reset)
start_state_fraction: 0.0                # share of resets from a captured grasp (crossdex start-states;
                                         # a curriculum/diagnostic, not in the paper; docs/training.md)
start_state_stages: null                 # which captured stages those resets use, e.g. [pregrasp, grasp] (null: all
                                         # in the bank; reach, approach, pregrasp, grasp: crossdex.envs.start_states)
reward:
  distance_clip: 0.5                     # tip and palm distances capped here in r_dis (official CrossDex code)
  object_point: com                      # distances and H from the object's centre of mass ("base": frame origin)
  lift_bonus: near                       # r_height's 1/(|H-0.6|+1): near = whenever the hand is near (the paper's
                                         # formula); at_goal = only within 5 cm of the goal height (official code)
  fall_penalty: 0.0                      # subtracted when the object falls off the table (paper: none; docs/findings.md)
  max_horizontal_offset: null            # m: object farther than this in xy from its start -> r_height 0, not lifted
                                         # (official code: 0.4; null: no limit, the paper's text)
