# JEDI learns bsuite's Catch on 2 CPU cores (docs/catch.md has the learning curves and timings).
#   jedi fit --config configs/catch.yaml --seed_everything 1
seed_everything: 1
trainer:
  max_epochs: 25                  # the run's length and its timings: docs/catch.md
  accelerator: auto
  devices: 1
  default_root_dir: null
  log_every_n_steps: 10
data:
  game: Catch
  env: {size: 32}                 # Catch's 10x5 board drawn at 32x32: a quarter of 64x64's pixels to encode
  frame_shape: [32, 32, 3]
  phases:
    dynamics: {batch_size: 16, segment_length: 6, steps_per_epoch: 180, first_epoch_steps: 1500}  # DIAMOND: 400
    reward_end: {batch_size: 16, segment_length: 10, steps_per_epoch: 30, first_epoch_steps: 800, beyond_end: true}
    actor_critic: {batch_size: 32, segment_length: 4, steps_per_epoch: 40, first_epoch_steps: 200}
model:
  channels_last: true             # NHWC convs, faster with oneDNN on CPU (docs/catch.md)
  dynamics:
    class_path: jedi.models.dynamics.LatentDiffusion
    init_args: {frame_size: 32, encoder_channels: [16, 16, 16, 16], encoder_downsample: [true, true, false, false],
                channels: [32], cond_dim: 128,  # D: the paper's one-level UNet at 32 channels
                # the paper's 3-step sigma levels 5 -> 0.283 -> 0.002 -> 0 without the call at sigma 0.002: 2 calls
                # of D per step, not 3 (tools/analysis/open_loop.py compares the two on a run; docs/catch.md)
                diffusion: {sampling_steps: 2, sigma_min: 0.283}}
  reward_end: {channels: 16, depths: [1, 1], cond_dim: 32, lstm_dim: 128}
  world_model_optim:
    dynamics: {lr: 3.0e-4, warmup_steps: 100, max_grad_norm: 1.0}
    reward_end: {lr: 3.0e-4, warmup_steps: 50, max_grad_norm: 100.0}
  actor_critic:
    lstm_dim: 128
    horizon: 10
    entropy_weight: 0.03          # the paper: 0.001; 0.01 let the policy collapse on one seed in five (docs/catch.md)
    optim: {lr: 1.0e-3, weight_decay: 0.0, warmup_steps: 50, max_grad_norm: 100.0}
collector:
  budget: 2900                    # 500 random steps, then 100 per epoch
  steps_per_epoch: 100
  first_epoch_min_steps: 500
  first_epoch_max_steps: 500
  first_epoch_min_rewards: 10
  epsilon: 0.2                    # DIAMOND's 0.01 left R blind to catches the policy never made (docs/catch.md)
periodic_checkpoint:
  every_n_epochs: 5              # epoch0005.ckpt, epoch0010.ckpt, ... beside last.ckpt (jedi dream --ckpt epoch0010)
evaluation:
  episodes: 100
  num_envs: 10
  every_n_epochs: 5               # 20 test episodes every 5 epochs: the learning curve in evaluations.csv
  episodes_during_training: 20
