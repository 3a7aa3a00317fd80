# The stochastic variant of the DIAMOND baseline: pixel_diffusion.yaml with frame skip in [2, 6] and S_churn 1.
#   jedi fit --config configs/jedi.yaml --config configs/ablations/pixel_diffusion_stochastic.yaml
data:
  env: {frame_skip: [2, 6]}
model:
  method: PixelDiffusion-stochastic
  dynamics:
    class_path: jedi.models.dynamics.PixelDiffusion
    prior_init_args: discard        # the base's latent init_args do not apply
    init_args:
      channels: [64, 64, 64, 64]
      depths: [2, 2, 2, 2]
      attention: [false, false, false, false]
      cond_dim: 256
      diffusion: {sigma_data: 0.5, offset_noise: 0.3, random_switch: 1.0, s_churn: 1.0}
  reward_end: {channels: 32, depths: [2, 2, 2, 2], cond_dim: 128, lstm_dim: 512, pair: true, downsample: true, attention: true}
  world_model_optim:
    dynamics: {warmup_steps: 100}   # DIAMOND's D warm-up (1000 is JEDI's change)
  actor_critic:
    encoder_channels: [32, 32, 64, 64]
    encoder_downsample: [true, true, true, true]
