# The DIAMOND baseline (docs/ablations.md): EDM on 3x64x64 frames, R on frame pairs, an actor-critic with its own CNN.
#   jedi fit --config configs/jedi.yaml --config configs/ablations/pixel_diffusion.yaml
# Parameters (18 actions): denoiser 4.41M, reward/end 5.90M, actor-critic 3.24M, as in DIAMOND's code.
model:
  method: PixelDiffusion
  dynamics:
    class_path: jedi.models.dynamics.PixelDiffusion
    prior_init_args: discard        # the base's latent init_args do not apply
    init_args:
      channels: [64, 64, 64, 64]
      depths: [2, 2, 2, 2]
      attention: [false, false, false, false]   # self-attention only in the UNet's two middle blocks
      cond_dim: 256
      diffusion:
        sigma_data: 0.5
        offset_noise: 0.3
        random_switch: 1.0        # DIAMOND: the second term always conditions on the first's (quantized) prediction
  reward_end: {channels: 32, depths: [2, 2, 2, 2], cond_dim: 128, lstm_dim: 512, pair: true, downsample: true, attention: true}
  world_model_optim:
    dynamics: {warmup_steps: 100}   # DIAMOND's D warm-up (1000 is JEDI's change)
  actor_critic:
    encoder_channels: [32, 32, 64, 64]
    encoder_downsample: [true, true, true, true]
