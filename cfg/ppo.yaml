# PPO teacher (rsl-rl 5.5 OnPolicyRunner); keys under runner/algorithm/actor/critic map one to one onto rsl-rl's.
# Defaults are the paper's values (CrossDex appendix / MultiDexGraspPPO.yaml).
minibatch_size: 16384            # samples per mini-batch; num_mini_batches = num_envs * num_steps_per_env / this
runner:
  num_steps_per_env: 8
  save_interval: 50
  keep_checkpoints: 10           # newest checkpoints a run keeps (0: all); not an rsl-rl key (crossdex.rl.runner)
  check_for_nan: true
  logger: tensorboard
  obs_groups: {actor: [policy], critic: [policy]}
  tf32: true                     # CUDA only: TF32 matmuls (crossdex.rl.runner); not an rsl-rl key
  arm_init_std: null             # initial std of the 6 arm actions alone (null: actor init_std); not an rsl-rl key
algorithm:
  class_name: PPO
  num_learning_epochs: 5
  clip_param: 0.2
  gamma: 0.96
  lam: 0.95
  value_loss_coef: 1.0
  entropy_coef: 0.0
  learning_rate: 3.0e-4
  max_grad_norm: 1.0
  optimizer: adam
  schedule: adaptive
  desired_kl: 0.016
  use_clipped_value_loss: true
actor:
  class_name: MLPModel
  hidden_dims: [1024, 1024, 512, 512]
  activation: elu
  obs_normalization: true         # running mean/std of the observations (rsl-rl EmpiricalNormalization)
  distribution_cfg: {class_name: GaussianDistribution, init_std: 0.8}
critic:
  class_name: MLPModel
  hidden_dims: [1024, 1024, 512, 512]
  activation: elu
  obs_normalization: true
