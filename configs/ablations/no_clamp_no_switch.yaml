# Technical ablation: neither the tanh clamp C(z) on E's and D's outputs nor the random switch.
#   jedi fit --config configs/jedi.yaml --config configs/ablations/no_clamp_no_switch.yaml
model:
  method: JEDI-no-clamp-no-switch
  dynamics:
    init_args:
      clamp: null
      diffusion: {random_switch: 1.0}
