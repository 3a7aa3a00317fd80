"""The decoder ablation: JEDI plus a pixel decoder whose reconstruction gradients also train the encoder."""

from __future__ import annotations

from typing import Any

import torch

from jedi.models.decoder import Decoder
from jedi.models.dynamics.diffusion_dynamics import masked_mse
from jedi.models.dynamics.latent_diffusion import LatentDiffusion
from jedi.models.encoder import to_pixels


class LatentDiffusionDecoder(LatentDiffusion):
    """LatentDiffusion whose loss adds `reconstruction_weight` x MSE(decoder(z_t), frame_t) over the segment's frames.

    The decoder is trained with D (same optimizer); its gradient reaches E through z_t.
    """

    method = "JEDI+decoder"

    def __init__(self, *args: Any, reconstruction_weight: float = 1.0, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.decoder = Decoder(self.encoder_channels, self.encoder_downsample, stem=self.encoder_stem)
        self.reconstruction_weight = reconstruction_weight

    def reconstruction_loss(self, z: torch.Tensor, obs: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
        """MSE between decoded latents z (B, L, C, h, w) and the frames (B, L, 3, H, W) where mask (B, L) is true."""
        recon = self.decoder(z.flatten(0, 1))  # (B L, 3, H, W)
        return masked_mse(recon, to_pixels(obs.flatten(0, 1)), mask.flatten().float())

    def loss(self, batch: dict[str, Any]) -> tuple[torch.Tensor, dict[str, float]]:
        """The JEDI loss plus the weighted reconstruction loss (computed on the same encoding of the frames)."""
        z = self.encode(batch["obs"], batch["mask_obs"])  # (B, L, C, h, w) with gradient into E
        loss, logs = self.sequence_loss(self.for_dynamics(z), batch)
        recon = self.reconstruction_loss(z, batch["obs"], batch["mask_obs"])
        logs |= {"loss_denoising": loss.item(), "loss_reconstruction": recon.item()}
        loss = loss + self.reconstruction_weight * recon
        logs["loss"] = loss.item()
        return loss, logs
