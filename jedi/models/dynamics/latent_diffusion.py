"""JEDI's dynamics: EDM diffusion in the latent space of an encoder trained only by denoising and reward gradients."""

from __future__ import annotations

import random
from typing import Any

import torch
from torch import nn

from jedi.models.denoiser import LatentDenoiser
from jedi.models.diffusion import EDMPrecond, Sampler, TrainingNoise
from jedi.models.dynamics.base import Dynamics
from jedi.models.encoder import Encoder, soft_clamp, to_pixels


def masked_mse(prediction: torch.Tensor, target: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    """Mean squared error over the samples (B, ...) where mask (B,) is true."""
    per_sample = (prediction - target).pow(2).flatten(1).mean(1)  # (B,)
    return (per_sample * mask).sum() / mask.sum().clamp(min=1)


class LatentDiffusion(Dynamics):
    """E (frames -> clamped latents) and the latent denoiser D, trained with the JEDI loss (DESIGN.md §4).

    Each loss term conditions D on 4 latents of E (with gradient, so E learns through them) and denoises a
    stop-gradient target latent; the second term's newest conditioning latent is, with probability
    `random_switch`, D's own one-step prediction instead of E's latent.
    """

    method = "JEDI"

    def __init__(
        self,
        num_actions: int = 18,
        num_conditioning: int = 4,
        encoder_channels: tuple[int, ...] = (32, 32, 32, 16),
        encoder_downsample: tuple[bool, ...] = (True, True, True, False),
        clamp: float = 3.0,
        channels: int = 160,
        num_blocks: int = 1,
        cond_dim: int = 256,
        sigma_data: float = 1.0,
        p_mean: float = -0.4,
        p_std: float = 1.2,
        sigma_min_train: float = 2e-3,
        sigma_max_train: float = 20.0,
        offset_noise: float = 0.3,
        sampling_steps: int = 3,
        sampling_order: int = 1,
        sigma_min: float = 2e-3,
        sigma_max: float = 5.0,
        rho: float = 7.0,
        s_churn: float = 0.0,
        random_switch: float = 0.5,
        encoder_lr_scale: float = 0.3,
        frame_size: int = 64,
    ) -> None:
        super().__init__()
        self.num_conditioning = num_conditioning
        self.encoder = Encoder(3, tuple(encoder_channels), tuple(encoder_downsample), clamp)
        down = 2 ** sum(bool(d) for d in encoder_downsample)
        self.state_shape = (encoder_channels[-1], frame_size // down, frame_size // down)
        self.denoiser = LatentDenoiser(num_actions, encoder_channels[-1], num_conditioning, channels, num_blocks, cond_dim)
        self.precond = EDMPrecond(sigma_data)
        self.noise = TrainingNoise(p_mean, p_std, sigma_min_train, sigma_max_train, offset_noise)
        self.sampler = Sampler(sampling_steps, sigma_min, sigma_max, rho, sampling_order, s_churn)
        self.clamp = clamp
        self.random_switch = random_switch
        self._encoder_lr_scale = encoder_lr_scale

    @property
    def encoder_lr_scale(self) -> float:
        """The paper's 0.3: E learns at 0.3x the rate of the optimizer it is part of."""
        return self._encoder_lr_scale

    def encoder_parameters(self) -> list[nn.Parameter]:
        """E's parameters."""
        return list(self.encoder.parameters())

    def encode(self, obs: torch.Tensor) -> torch.Tensor:
        """uint8 frames (B, L, 3, H, W) -> latents (B, L, 16, 8, 8) in (-clamp, clamp)."""
        b, length = obs.shape[:2]
        z = self.encoder(to_pixels(obs.flatten(0, 1)))  # (B L, C, h, w)
        return z.view(b, length, *z.shape[1:])

    def denoise(self, z_sigma: torch.Tensor, sigma: torch.Tensor, z_cond: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
        """D(z_sigma; sigma) = c_skip z_sigma + c_out F(c_in z_sigma, ...), clamped like E's output; sigma (B,)."""
        f_x = self.network(z_sigma, sigma, z_cond, actions)  # (B, C, h, w)
        return soft_clamp(self.precond.denoised(z_sigma, sigma.view(-1, 1, 1, 1), f_x), self.clamp)

    def network(self, z_sigma: torch.Tensor, sigma: torch.Tensor, z_cond: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
        """F's output for noisy latents z_sigma (B, C, h, w) at noise levels sigma (B,)."""
        s = sigma.view(-1, 1, 1, 1)
        z_cond = z_cond / self.precond.sigma_data  # (B, n, C, h, w)
        return self.denoiser(self.precond.c_in(s) * z_sigma, self.precond.c_noise(sigma), z_cond, actions)

    def term(self, z_cond: torch.Tensor, actions: torch.Tensor, z_target: torch.Tensor, mask: torch.Tensor
             ) -> tuple[torch.Tensor, torch.Tensor]:
        """One loss term and D's one-step prediction: MSE of F against (z0 - c_skip z_sigma) / c_out, target detached."""
        z0 = z_target.detach()  # (B, C, h, w) stop-gradient target
        sigma = self.noise.sample_sigma(z0.shape[0], z0.device)  # (B,)
        s = sigma.view(-1, 1, 1, 1)
        z_sigma = self.noise.add_noise(z0, sigma)  # (B, C, h, w), no gradient: built from z0
        f_x = self.network(z_sigma, sigma, z_cond, actions)  # (B, C, h, w)
        loss = masked_mse(f_x, self.precond.target(z0, z_sigma, s), mask.float())
        z_hat = soft_clamp(self.precond.denoised(z_sigma, s, f_x), self.clamp)  # (B, C, h, w)
        return loss, z_hat

    def loss(self, batch: dict[str, Any]) -> tuple[torch.Tensor, dict[str, float]]:
        """The JEDI loss on segments of n + k frames: k terms, each denoising frame n + i from the n before it."""
        n = self.num_conditioning
        z = self.encode(batch["obs"])  # (B, L, C, h, w) with gradient into E
        actions, mask = batch["action"], batch["mask_obs"]  # (B, L) each
        terms = z.shape[1] - n
        if terms < 1:
            raise ValueError(f"world-model segments need more than {n} frames, got {z.shape[1]}")
        cond = list(z[:, :n].unbind(1))  # n x (B, C, h, w)
        losses, switched = [], 0
        for i in range(terms):
            loss_i, z_hat = self.term(torch.stack(cond[-n:], 1), actions[:, i:i + n], z[:, n + i], mask[:, n + i])
            losses.append(loss_i)
            use_prediction = i + 1 < terms and random.random() < self.random_switch
            switched += use_prediction
            cond.append(z_hat if use_prediction else z[:, n + i])
        loss = torch.stack(losses).mean()
        logs = {"loss": loss.item(), "switched": float(switched)}
        logs |= {f"loss_term{i + 1}": term.item() for i, term in enumerate(losses)}
        return loss, logs

    @torch.no_grad()
    def imagine_step(self, states: torch.Tensor, actions: torch.Tensor, generator: torch.Generator | None = None) -> torch.Tensor:
        """Sample z_{t+1} (B, C, h, w) from states (B, n, C, h, w) and actions (B, n) with the EDM sampler."""
        x = self.sampler.initial_noise((states.shape[0], *self.state_shape), states.device, generator)  # (B, C, h, w)
        return self.sampler.sample(lambda z, sigma: self.denoise(z, sigma, states, actions), x, generator)
