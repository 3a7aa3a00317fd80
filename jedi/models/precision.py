"""The float32 islands of mixed-precision training: what runs outside autocast under `--trainer.precision bf16-mixed`.

Under Lightning's `bf16-mixed` the training step runs in `torch.autocast`: convolutions, matmuls and linear
layers compute in bfloat16 (8 bits of mantissa). The parts whose numbers must not be rounded to that run in
float32 inside `float32_region` (docs/training.md, "Mixed precision"): the noise level's Fourier features, the
recurrent cores and heads of R and of the actor-critic. Every state the models hand on (E's latents, D's
output, logits, values, recurrent states) is float32, so EDM's preconditioning, the sampler, the losses, the
λ-returns and the imagination stream compute in float32 whatever the precision.
"""

from __future__ import annotations

import torch


def float32_region(like: torch.Tensor) -> torch.autocast:
    """A context in which autocast is off on `like`'s device type: ops there compute in their inputs' dtype."""
    return torch.autocast(like.device.type, enabled=False)
