"""JEDI's latent denoiser network F: the 4 past latents stacked with the noisy next latent, AdaGN on actions and c_noise."""

from __future__ import annotations

import torch
from torch import nn

from jedi.models.blocks import FourierFeatures, ResBlock, conv3x3, group_norm


class ActionNoiseCondition(nn.Module):
    """The conditioning vector MLP(Fourier(c_noise) + concat of the past actions' embeddings) (DIAMOND)."""

    def __init__(self, num_actions: int, num_conditioning: int, cond_dim: int) -> None:
        super().__init__()
        if cond_dim % num_conditioning:
            raise ValueError(f"cond_dim {cond_dim} must be divisible by num_conditioning {num_conditioning}")
        self.noise_emb = FourierFeatures(cond_dim)
        self.act_emb = nn.Embedding(num_actions, cond_dim // num_conditioning)
        self.proj = nn.Sequential(nn.Linear(cond_dim, cond_dim), nn.SiLU(), nn.Linear(cond_dim, cond_dim))

    def forward(self, c_noise: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
        """c_noise (B,), actions (B, n) -> (B, cond_dim)."""
        return self.proj(self.noise_emb(c_noise) + self.act_emb(actions).flatten(1))  # (B, cond_dim)


class LatentDenoiser(nn.Module):
    """F(c_in * z_sigma, z_{t-3..t}, a_{t-3..t}, c_noise): conv in, residual blocks (no downsampling), conv out.

    The paper's defaults: one residual level of 1 block, 160 channels, conditioning dim 256, 16-channel latents.
    """

    def __init__(
        self,
        num_actions: int,
        latent_channels: int = 16,
        num_conditioning: int = 4,
        channels: int = 160,
        num_blocks: int = 1,
        cond_dim: int = 256,
    ) -> None:
        super().__init__()
        self.condition = ActionNoiseCondition(num_actions, num_conditioning, cond_dim)
        self.conv_in = conv3x3((num_conditioning + 1) * latent_channels, channels)
        self.blocks = nn.ModuleList(ResBlock(channels, channels, cond_dim) for _ in range(num_blocks))
        self.norm_out = group_norm(channels)
        self.conv_out = conv3x3(channels, latent_channels)
        nn.init.zeros_(self.conv_out.weight)
        nn.init.zeros_(self.conv_out.bias)

    def forward(self, z_in: torch.Tensor, c_noise: torch.Tensor, z_cond: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
        """z_in = c_in * z_sigma (B, C, H, W), c_noise (B,), z_cond (B, n, C, H, W), actions (B, n) -> F (B, C, H, W)."""
        cond = self.condition(c_noise, actions)  # (B, cond_dim)
        x = self.conv_in(torch.cat([z_cond.flatten(1, 2), z_in], dim=1))  # (B, channels, H, W)
        for block in self.blocks:
            x = block(x, cond)  # (B, channels, H, W)
        return self.conv_out(nn.functional.silu(self.norm_out(x)))  # (B, C, H, W)
