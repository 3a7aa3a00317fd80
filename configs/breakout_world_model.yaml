# A JEDI world model of real ALE Breakout on one CPU core, for `jedi dream` (docs/dream.md has its time):
# random-policy data and the world-model phases only (no actor-critic updates, no evaluation).
#   jedi fit --config configs/breakout_world_model.yaml
#   jedi fit --config configs/breakout_world_model.yaml --config configs/breakout_world_model_pixel.yaml
#   jedi dream runs/breakout-world-model/JEDI --actions real
seed_everything: 1
trainer:
  max_epochs: 3
  accelerator: auto
  devices: 1
  default_root_dir: runs/breakout-world-model/JEDI
  log_every_n_steps: 20
data:
  game: Breakout
  phases:
    dynamics: {batch_size: 16, segment_length: 6, steps_per_epoch: 200, first_epoch_steps: 1000}
    reward_end: {batch_size: 16, segment_length: 19, steps_per_epoch: 50, first_epoch_steps: 100, beyond_end: true}
    actor_critic: {batch_size: 8, segment_length: 4, steps_per_epoch: 0, first_epoch_steps: 0}  # no policy learning
model:
  channels_last: true
  dynamics:
    class_path: jedi.models.dynamics.LatentDiffusion
    init_args: {channels: [64], cond_dim: 128}   # the paper's E and one-level D, at 64 channels instead of 160
  reward_end: {channels: 16, depths: [1, 1, 1, 1], cond_dim: 64, lstm_dim: 128}
  world_model_optim:
    dynamics: {lr: 3.0e-4, warmup_steps: 100, max_grad_norm: 1.0}
    reward_end: {lr: 3.0e-4, warmup_steps: 50, max_grad_norm: 100.0}
  actor_critic: {lstm_dim: 64, horizon: 5}
collector:
  budget: 3500                    # 3000 random steps, then 250 per epoch, all random (epsilon 1)
  steps_per_epoch: 250
  first_epoch_min_steps: 3000
  first_epoch_max_steps: 3000
  first_epoch_min_rewards: 1
  epsilon: 1.0
evaluation:
  episodes: 0
  every_n_epochs: 0
