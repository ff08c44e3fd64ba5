# The recipe of the H200 mug teacher (docs/findings.md, 2026-12-21), not the paper's: `make teacher OBJ=025_mug
# RECIPE=grasp-curriculum` or `crossdex teacher --recipe grasp-curriculum`. Keys of --env/--scene/--ppo on the command
# line win over these (a whole key each: a `reward={...}` there replaces the reward below). Half of the resets start
# from states captured along a scripted grasp (`crossdex start-states --object <obj>` first: the stages are
# in <cache>/start_states/<obj>/); the arm moves its palm (cartesian), starts with the elbow bent (away from the
# stretched, singular zero pose) and lifted steps add up over an episode (the official code's training rule).
env:
  reward: {fall_penalty: 10.0, lift_bonus: at_goal, max_horizontal_offset: 0.4}
  start_state_fraction: 0.5
  start_state_stages: [reach, approach, pregrasp, grasp]
  arm_action: cartesian
  success_rule: cumulative
  arm_rest_pose: [0.0, 0.0, 0.8, 0.0, 0.0, 0.0]
scene: {}
ppo: {}
