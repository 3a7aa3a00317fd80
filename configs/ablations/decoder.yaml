# Ablation (i): JEDI plus a pixel decoder; its reconstruction gradients also train the encoder.
#   jedi fit --config configs/jedi.yaml --config configs/ablations/decoder.yaml
model:
  method: JEDI-decoder
  dynamics:
    class_path: jedi.models.dynamics.LatentDiffusionDecoder
    prior_init_args: keep        # keep the base config's LatentDiffusion init_args
    init_args:
      reconstruction_weight: 1.0
