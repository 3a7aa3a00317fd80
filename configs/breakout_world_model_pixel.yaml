# The pixel_diffusion (DIAMOND) world model at the same wall-clock budget as configs/breakout_world_model.yaml:
#   jedi fit --config configs/breakout_world_model.yaml --config configs/breakout_world_model_pixel.yaml
# Its D updates cost more than JEDI's on CPU, so it makes fewer of them in that budget (docs/dream.md has the rates).
trainer:
  default_root_dir: runs/breakout-world-model/PixelDiffusion
data:
  phases:
    dynamics: {steps_per_epoch: 120, first_epoch_steps: 600}
    reward_end: {steps_per_epoch: 30, first_epoch_steps: 60}
    actor_critic: {batch_size: 8, segment_length: 4, steps_per_epoch: 0, first_epoch_steps: 0}
model:
  method: PixelDiffusion
  dynamics:
    class_path: jedi.models.dynamics.PixelDiffusion
    prior_init_args: discard
    init_args: {channels: [32, 32, 32, 32], depths: [1, 1, 1, 1], cond_dim: 128}
  reward_end: {pair: true, downsample: true}
  actor_critic:
    encoder_channels: [16, 16, 32, 32]
    encoder_downsample: [true, true, true, true]
