# Technical ablation: without the random switch, the second loss term always conditions on D's one-step
# prediction (DIAMOND's autoregressive step) instead of half of the time.
#   jedi fit --config configs/jedi.yaml --config configs/ablations/no_random_switch.yaml
model:
  method: JEDI-no-switch
  dynamics:
    init_args:
      diffusion: {random_switch: 1.0}
