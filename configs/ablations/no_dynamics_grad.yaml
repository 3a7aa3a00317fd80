# Ablation (iii): the denoising loss does not reach the encoder; E learns from R's loss alone.
#   jedi fit --config configs/jedi.yaml --config configs/ablations/no_dynamics_grad.yaml
model:
  method: JEDI-no-dynamics-grad
  dynamics:
    init_args:
      dynamics_grad: false
