# The pixel_diffusion sizes of tests/data/diamond_agent.pt, a DIAMOND agent saved by DIAMOND's own code with random
# weights (python -m tools.parity.diamond_parity --record-agent), small enough for a test: `jedi evaluate` loads it.
model:
  method: DIAMOND
  dynamics:
    class_path: jedi.models.dynamics.PixelDiffusion
    init_args:
      channels: [4, 4]
      depths: [1, 1]
      attention: [false, false]
      cond_dim: 8
  reward_end: {channels: 4, depths: [1, 1, 1, 1, 1], cond_dim: 4, lstm_dim: 8, pair: true, downsample: true, attention: true}
  actor_critic:
    lstm_dim: 8
    encoder_channels: [4, 4, 4, 4]
    encoder_downsample: [true, true, true, true]
