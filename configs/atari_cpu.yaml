# JEDI on any Atari100k game on one CPU core, under the Atari100k protocol at 20,000 env steps and reduced sizes
# (docs/atari_cpu.md has every choice with its measured cost and its reason):
#   OMP_NUM_THREADS=1 jedi fit --config configs/atari_cpu.yaml --data.game KungFuMaster --seed_everything 1
seed_everything: 1
trainer:
  max_epochs: 151                 # 5,000 random steps, then 100 per epoch: the collector's budget of 20,000 at epoch 151
  max_time: "00:01:55:00"         # a guard for slower CPUs: a run stopped here is scored at the steps it reached
  accelerator: cpu
  devices: 1
  default_root_dir: null
  log_every_n_steps: 20
data:
  game: Breakout
  phases:
    dynamics: {batch_size: 16, segment_length: 6, steps_per_epoch: 60, first_epoch_steps: 1500}
    reward_end: {batch_size: 16, segment_length: 10, steps_per_epoch: 40, first_epoch_steps: 1000, beyond_end: true}
    actor_critic: {batch_size: 32, segment_length: 4, steps_per_epoch: 30, first_epoch_steps: 100}
model:
  channels_last: true             # NHWC convs: faster on CPU (docs/benchmarks.md)
  dynamics:
    class_path: jedi.models.dynamics.LatentDiffusion
    init_args: {encoder_stem: 4, encoder_channels: [16, 16, 16], encoder_downsample: [true, false, false],
                channels: [48], cond_dim: 128,  # E: a 4x4 stride-4 patchify stem, 64 -> 16 -> 8; D: 48 channels
                output_clamp: hard,             # D's estimate clipped to C's range, not squashed again by C
                # EDM's levels at the latents' scale (std about 0.3), the training noise moved up (p_mean 0.5 at
                # sigma_data 0.3, against EDM's -1.2 at 1): D learns the conditional mean and the action's effect
                diffusion: {sampling_steps: 2, sigma_data: 0.3, offset_noise: 0.09, p_mean: 0.5, sigma_min_train: 0.0006,
                            sigma_max_train: 6.0, sigma_max: 1.5, sigma_min: 0.085}}  # 2 calls of D per imagined step
  reward_end: {channels: 16, depths: [1, 1], cond_dim: 32, lstm_dim: 128,
               pair: true,        # DIAMOND's (z_t, z_t+1): R reads the step's outcome (the paper: z_t alone)
               balance: 0.5}      # the rare reward classes weighted up (the paper: 0, the plain mean)
  world_model_optim:
    dynamics: {lr: 3.0e-4, warmup_steps: 100, max_grad_norm: 1.0}
    reward_end: {lr: 3.0e-4, warmup_steps: 50, max_grad_norm: 100.0}
  actor_critic:
    lstm_dim: 256
    horizon: 5                    # the paper: 15; short rollouts lean on R at the real first step
    backup_every: 5
    entropy_weight: 0.001
    expected_reward: true         # R's P(+1) - P(-1) at each imagined step, not a sampled class (DIAMOND: sampled)
    anchor_weight: 0.1            # a trust region: + 0.1 KL(pi_anchor || pi), pi_anchor an EMA of the network
    anchor_rate: 0.02             # (DIAMOND: none); the anchor follows the trained network 2% of the way per update
    optim: {lr: 3.0e-4, weight_decay: 0.0, warmup_steps: 50, max_grad_norm: 100.0}
collector:
  budget: 20000
  steps_per_epoch: 100
  first_epoch_min_steps: 5000
  first_epoch_max_steps: 5000
  first_epoch_min_rewards: 0
  epsilon: 0.1                    # DIAMOND: 0.01
periodic_checkpoint:
  every_n_epochs: 10
diagnostics:
  every_n_epochs: 10
evaluation:
  episodes: 100
  num_envs: 10
  every_n_epochs: 10              # 10 test episodes every 10 epochs: the learning curve in evaluations.csv
  episodes_during_training: 10
