"""D's network F (DIAMOND's `InnerModel`): the past states stacked with the noisy next state, a UNet with AdaGN."""

from __future__ import annotations

import torch
from torch import nn

from jedi.models.blocks import FourierFeatures, conv3x3, group_norm
from jedi.models.unet import UNet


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
        """c_noise (B,) or (1,), actions (B, n) -> (B, cond_dim)."""
        return self.proj(self.noise_emb(c_noise) + self.act_emb(actions).flatten(1))  # (B, cond_dim)


class DenoiserNet(nn.Module):
    """F(c_in * x_sigma, c_noise, x_cond / sigma_data, actions): conv in, DIAMOND's UNet, GroupNorm -> SiLU -> conv out.

    DIAMOND's pixel denoiser is 4 levels of 64 channels, depths 2 (4.41M parameters, 18 actions); JEDI's latent
    denoiser is the same class at one level without downsampling, depths [1], 160 channels on 16-channel latents
    (4.33M parameters): conv in, one down block, the two middle attention blocks, two up blocks with skips.
    """

    def __init__(
        self,
        num_actions: int,
        state_channels: int = 16,
        num_conditioning: int = 4,
        channels: tuple[int, ...] = (160,),
        depths: tuple[int, ...] = (1,),
        attention: tuple[bool, ...] = (False,),
        cond_dim: int = 256,
    ) -> None:
        super().__init__()
        self.condition = ActionNoiseCondition(num_actions, num_conditioning, cond_dim)
        self.conv_in = conv3x3((num_conditioning + 1) * state_channels, channels[0])
        self.unet = UNet(cond_dim, tuple(depths), tuple(channels), tuple(attention))
        self.norm_out = group_norm(channels[0])
        self.conv_out = conv3x3(channels[0], state_channels)
        nn.init.zeros_(self.conv_out.weight)

    def forward(self, x_in: torch.Tensor, c_noise: torch.Tensor, x_cond: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
        """x_in = c_in * x_sigma (B, C, H, W), c_noise (B,), x_cond (B, n, C, H, W), actions (B, n) -> F (B, C, H, W).

        F is float32 under autocast too: EDM's preconditioning and the loss combine it with float32 sigmas.
        """
        cond = self.condition(c_noise, actions)  # (B, cond_dim)
        x = self.conv_in(torch.cat([x_cond.flatten(1, 2), x_in], dim=1))  # (B, channels[0], H, W)
        x = self.unet(x, cond)  # (B, channels[0], H, W)
        return self.conv_out(nn.functional.silu(self.norm_out(x))).float()  # (B, C, H, W)
