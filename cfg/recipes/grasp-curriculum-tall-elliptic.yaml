# grasp-curriculum-tall with elliptic friction cones (MuJoCo's default is pyramidal, as is cfg/scene.yaml): the
# mustard bottle's scripted side grasp, lifted, holds far more often with them (docs/scene.md; docs/findings.md,
# 2026-12-22), and grasp-curriculum-tall itself (pyramidal) trained a bottle teacher that never succeeded (425 it,
# docs/results.md).
# `crossdex teacher --recipe grasp-curriculum-tall-elliptic`.
env:
  reward: {fall_penalty: 30.0, lift_bonus: at_goal, max_horizontal_offset: 0.4}
  start_state_fraction: 0.75
  start_state_stages: [reach, approach, pregrasp, grasp]
  arm_action: cartesian
  success_rule: cumulative
  arm_rest_pose: [0.0, 0.0, 0.8, 0.0, 0.0, 0.0]
scene: {cone: elliptic}
ppo: {}
