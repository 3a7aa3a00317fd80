# The world model of configs/atari_cpu.yaml alone, on a recorded dataset (docs/atari_cpu.md): E, D and R trained with
# the CPU setting's sizes and update counts, nothing collected, no actor-critic updates, no test episodes.
#   python -m tools.analysis.record_dataset Boxing datasets/Boxing
#   OMP_NUM_THREADS=1 jedi fit --config configs/atari_cpu.yaml --config configs/atari_cpu_world_model.yaml \
#       --data.game Boxing --data.fixed_replay datasets/Boxing/train --trainer.default_root_dir runs/wm-Boxing
data:
  recency: null                   # every recorded step equally likely (the online run weights recent episodes up)
  phases:                         # data.phases is replaced whole: D and R as in configs/atari_cpu.yaml, no actor-critic
    dynamics: {batch_size: 16, segment_length: 6, steps_per_epoch: 60, first_epoch_steps: 1500}
    reward_end: {batch_size: 16, segment_length: 10, steps_per_epoch: 40, first_epoch_steps: 1000, beyond_end: true}
    actor_critic: {batch_size: 32, segment_length: 4, steps_per_epoch: 0, first_epoch_steps: 0}
collector:
  budget: 0                       # a recorded dataset is never appended to
evaluation:
  episodes: 0
  every_n_epochs: 0
