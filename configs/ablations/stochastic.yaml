# The stochastic variant: frame skip drawn uniformly in [2, 6] at every step, S_churn 1 in the sampler.
#   jedi fit --config configs/jedi.yaml --config configs/ablations/stochastic.yaml
data:
  env: {frame_skip: [2, 6]}
model:
  method: JEDI-stochastic
  dynamics:
    init_args:
      diffusion: {s_churn: 1.0}
