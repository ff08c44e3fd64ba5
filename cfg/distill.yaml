# DAgger distillation of the teachers into the PointNet student (crossdex.rl.dagger.DaggerCfg).
num_steps_per_env: 8        # rollout steps per iteration (the paper's value)
num_learning_epochs: 5
minibatch_size: 4096
learning_rate: 3.0e-4
max_grad_norm: 1.0
teacher_mix_iterations: 0   # beta_t = max(0, 1 - it / this) of envs act with the teacher action (0: pure DAgger,
                            # the student always acts; the teacher only labels)
save_interval: 50
matmul_precision: highest   # torch.set_float32_matmul_precision for the whole process: highest (fp32, PyTorch's
                            # default), high (TF32 matmuls on CUDA: several times faster on an H100; not measured
                            # here yet, tools/bench_student.py)
student:
  conv_channels: [64, 128]
  point_mlp: [256, 256]
  pool_before_mlp: false    # true: max-pool after the two convolutions, point_mlp on the pooled feature (PointNet's
                            # order, ~13x fewer multiply-adds per point; a different network: compare before use)
  head_hidden: [1024, 512, 512]
  init_std: 0.8
