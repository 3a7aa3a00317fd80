# JEDI on Atari100k, the paper's setting: every number here is the paper's (or DIAMOND's) default (docs/agent.md).
#   jedi fit --config configs/jedi.yaml                       # Breakout, seed 1, run dir runs/Breakout-seed1
#   jedi fit --config configs/jedi.yaml --data.game Pong --seed_everything 2
#   jedi fit --config configs/jedi.yaml --ckpt_path last      # resume a killed run
seed_everything: 1
trainer:
  max_epochs: 1000                # 950 collecting epochs + 50 final ones (100k steps at 100 per epoch after the first)
  accelerator: auto               # CUDA when present, else CPU
  devices: 1
  default_root_dir: null          # null: runs/<game>-seed<seed>
  log_every_n_steps: 50
data:
  game: Breakout                  # any of the 26 Atari100k games (or Catch)
  env: {}                         # make_env options, e.g. {frame_skip: [2, 6]} for the stochastic variant
  recency: [0.1, 0.1, 0.1, 0.7]   # DIAMOND's episode weights over four chronological quarters
  phases:
    dynamics: {batch_size: 32, segment_length: 6, steps_per_epoch: 400, first_epoch_steps: 10000}
    reward_end: {batch_size: 32, segment_length: 19, steps_per_epoch: 400, first_epoch_steps: 10000, beyond_end: true}
    actor_critic: {batch_size: 32, segment_length: 4, steps_per_epoch: 400, first_epoch_steps: 5000}
model:
  dynamics:
    class_path: jedi.models.dynamics.LatentDiffusion
    init_args:
      num_conditioning: 4
      encoder_channels: [32, 32, 32, 16]
      encoder_downsample: [true, true, true, false]
      clamp: 3.0                  # C(z) = s tanh(z / s), s = 3, on E's and D's outputs
      channels: [160]             # DIAMOND's UNet at one level, no downsampling: 4.33M parameters (18 actions)
      depths: [1]
      attention: [false]          # self-attention only in the UNet's two middle blocks
      cond_dim: 256
      diffusion:                  # EDM's training and sampling settings (jedi.models.dynamics.DiffusionConfig)
        sigma_data: 1.0
        p_mean: -0.4
        p_std: 1.2
        sigma_min_train: 0.002
        sigma_max_train: 20.0
        offset_noise: 0.3
        sampling_steps: 3         # Euler, Karras schedule
        sampling_order: 1
        sigma_min: 0.002
        sigma_max: 5.0
        rho: 7.0
        s_churn: 0.0              # 1 for the stochastic runs
        sampler_form: diamond     # DIAMOND's sampler (N(0, 1) start, churn calls D at sigma); `edm`: the textbook
        random_switch: 0.5
      encoder_lr_scale: 0.3
  reward_end: {channels: 32, depths: [2, 2, 2, 2], cond_dim: 128, lstm_dim: 512, pair: false, attention: true}
  world_model_optim:
    dynamics: {lr: 1.0e-4, eps: 1.0e-8, weight_decay: 0.01, warmup_steps: 1000, max_grad_norm: 1.0}
    reward_end: {lr: 1.0e-4, eps: 1.0e-8, weight_decay: 0.01, warmup_steps: 100, max_grad_norm: 100.0}
  actor_critic:
    lstm_dim: 512
    horizon: 15                   # imagined episodes are truncated after 15 steps
    backup_every: 15              # imagined steps per actor-critic update
    gamma: 0.985
    lam: 0.95
    entropy_weight: 0.001
    value_weight: 1.0
    optim: {lr: 1.0e-4, eps: 1.0e-8, weight_decay: 0.0, warmup_steps: 100, max_grad_norm: 100.0}
collector:
  budget: 100000
  steps_per_epoch: 100
  first_epoch_min_steps: 5000
  first_epoch_max_steps: 10000
  first_epoch_min_rewards: 10
  epsilon: 0.01
periodic_checkpoint:
  every_n_epochs: 50              # besides last.ckpt, written every epoch
evaluation:
  episodes: 100
  num_envs: 8
  record: 0
