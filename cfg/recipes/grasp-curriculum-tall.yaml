# grasp-curriculum for a tall object that the policy drags off the table instead of lifting (the mustard bottle,
# docs/findings.md, 2026-12-21): from rest the bottle was pulled 0.54-0.82 m towards the arm and over the table's near
# edge, while from a captured grasp it was lifted in 0.63-0.84 of the episodes. So three quarters of the resets come
# from the captured stages (more practice of reach -> approach -> pregrasp, the part that fails from rest) and a
# fall costs 30 instead of 10. `crossdex teacher --recipe grasp-curriculum-tall`.
env:
  reward: {fall_penalty: 30.0, lift_bonus: at_goal, max_horizontal_offset: 0.4}
  start_state_fraction: 0.75
  start_state_stages: [reach, approach, pregrasp, grasp]
  arm_action: cartesian
  success_rule: cumulative
  arm_rest_pose: [0.0, 0.0, 0.8, 0.0, 0.0, 0.0]
scene: {}
ppo: {}
