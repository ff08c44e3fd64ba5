# Named episode start distributions: cfg/env.yaml keys that an evaluation (crossdex teacher --eval-starts,
# crossdex eval --start) or a recipe puts on top of a run's own settings. "own" (a run's own start) is not listed.
# official: the official CrossDex code's start (MultiDexGrasp.yaml, reset_idx): every arm and hand joint at its default
# position 0 plus resetDofPosRandomInterval 0.2 x (its [lower, upper] limits - 0), uniform; the arm stretched at
# the zero pose. The paper's numbers are scored from it.
official:
  arm_rest_pose: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
  reset_arm_noise: 0.2
  reset_arm_noise_unit: range
  reset_hand_noise: 0.2
