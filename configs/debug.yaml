# Every code path on real ALE Breakout in under a minute on 2 CPU cores: random first epoch, collection with the
# policy, all three update phases, checkpoints, final evaluation. Not for results.
#   jedi fit --config configs/debug.yaml
seed_everything: 0
trainer:
  max_epochs: 2
  accelerator: auto
  devices: 1
  default_root_dir: runs/debug
  log_every_n_steps: 1
data:
  game: Breakout
  env: {max_episode_frames: 4000}
  phases:
    dynamics: {batch_size: 4, segment_length: 6, steps_per_epoch: 2, first_epoch_steps: 3}
    reward_end: {batch_size: 4, segment_length: 19, steps_per_epoch: 2, first_epoch_steps: 3, beyond_end: true}
    actor_critic: {batch_size: 4, segment_length: 4, steps_per_epoch: 2, first_epoch_steps: 3}
model:
  dynamics:
    class_path: jedi.models.dynamics.LatentDiffusion
    init_args: {channels: [32], cond_dim: 64}
  reward_end: {channels: 32, depths: [1], cond_dim: 32, lstm_dim: 64}
  actor_critic: {lstm_dim: 64, horizon: 5}
collector:
  budget: 400
  steps_per_epoch: 50
  first_epoch_min_steps: 200
  first_epoch_max_steps: 300
  first_epoch_min_rewards: 1
evaluation:
  episodes: 2
  num_envs: 2
