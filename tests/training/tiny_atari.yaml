# An Atari run at the smallest sizes that run every phase: seconds per epoch on 2 CPU cores (tools/faults/ablate_load.py).
seed_everything: 1
trainer:
  max_epochs: 2
  accelerator: cpu
  devices: 1
  enable_progress_bar: false
  log_every_n_steps: 1
data:
  game: Breakout
  phases:
    dynamics: {batch_size: 4, segment_length: 6, steps_per_epoch: 2, first_epoch_steps: 3}
    reward_end: {batch_size: 4, segment_length: 10, steps_per_epoch: 2, first_epoch_steps: 3, beyond_end: true}
    actor_critic: {batch_size: 4, segment_length: 4, steps_per_epoch: 2, first_epoch_steps: 3}
model:
  dynamics:
    class_path: jedi.models.dynamics.LatentDiffusion
    init_args: {encoder_stem: 4, encoder_channels: [8, 8, 8], encoder_downsample: [true, false, false], channels: [16],
                cond_dim: 32}
  reward_end: {channels: 8, depths: [1], cond_dim: 16, lstm_dim: 16}
  actor_critic: {lstm_dim: 16, horizon: 5}
collector:
  budget: 120
  steps_per_epoch: 30
  first_epoch_min_steps: 90
  first_epoch_max_steps: 90
  first_epoch_min_rewards: 0
diagnostics: {segments: 8, steps: 6}
evaluation:
  episodes: 1
  num_envs: 1
  every_n_epochs: 0
