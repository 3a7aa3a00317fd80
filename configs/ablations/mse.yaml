# Ablation (ii): JEDI's encoder with a deterministic latent predictor trained by MSE (no diffusion).
#   jedi fit --config configs/jedi.yaml --config configs/ablations/mse.yaml
model:
  method: JEDI-MSE
  dynamics:
    class_path: jedi.models.dynamics.LatentMSE
    prior_init_args: keep        # keep the base config's LatentDiffusion init_args
