"""The MSE ablation: JEDI's encoder with a deterministic latent predictor regressed onto the stop-grad next latent."""

from __future__ import annotations

import torch

from jedi.models.dynamics.diffusion_dynamics import masked_mse
from jedi.models.dynamics.latent_diffusion import LatentDiffusion


class LatentMSE(LatentDiffusion):
    """No diffusion: D's network F, given zeros in place of the noisy latent and c_noise = 0, predicts z_{t+1}.

    Same encoder, conditioning, clamp and random switch as JEDI; the loss of each term is
    MSE(C(F(0, z_{t-3..t}, a_{t-3..t})), sg(z_{t+1})), and imagination takes the prediction as the next latent.
    """

    method = "JEDI-MSE"

    def predict(self, z_cond: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
        """The predicted next latent (B, C, h, w) from latents (B, n, C, h, w) and actions (B, n)."""
        b = z_cond.shape[0]
        zeros = z_cond.new_zeros((b, *self.state_shape))  # (B, C, h, w) no noisy input
        f_x = self.denoiser(zeros, z_cond.new_zeros(b), z_cond / self.precond.sigma_data, actions)  # (B, C, h, w)
        return self.clamp_output(f_x)

    def term(self, z_cond: torch.Tensor, actions: torch.Tensor, z_target: torch.Tensor, mask: torch.Tensor
             ) -> tuple[torch.Tensor, torch.Tensor]:
        """MSE of the prediction against the detached target latent, and the prediction."""
        z_hat = self.predict(z_cond, actions)  # (B, C, h, w)
        return masked_mse(z_hat, z_target.detach(), mask.float()), z_hat

    @torch.no_grad()
    def imagine_step(self, states: torch.Tensor, actions: torch.Tensor, generator: torch.Generator | None = None) -> torch.Tensor:
        """The deterministic next latent (B, C, h, w)."""
        return self.predict(states, actions)
