# configs/atari_cpu.yaml's D and R as the paper has them, on top of that config: EDM's noise levels at sigma_data 1
# with the CPU setting's 2 sampling steps, the tanh clamp on D's estimate, R reading z_t alone. The base of the
# fixed-data experiments in docs/atari_cpu.md, which measured each of the setting's D and R choices against it:
#   OMP_NUM_THREADS=1 jedi fit --config configs/atari_cpu.yaml --config configs/atari_cpu_world_model.yaml \
#       --config configs/atari_cpu_paper_levels.yaml --data.game Boxing --data.fixed_replay datasets/Boxing/train
model:
  dynamics:
    init_args:
      output_clamp: tanh
      diffusion: {sigma_data: 1.0, offset_noise: 0.3, p_mean: -0.4, sigma_min_train: 0.002, sigma_max_train: 20.0,
                  sigma_max: 5.0, sigma_min: 0.283}
  reward_end:
    pair: false
