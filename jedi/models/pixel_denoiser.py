"""DIAMOND's pixel denoiser network F: the 4 past frames stacked with the noisy next frame, a UNet with AdaGN."""

from __future__ import annotations

import torch
from torch import nn

from jedi.models.blocks import conv3x3, group_norm
from jedi.models.denoiser import ActionNoiseCondition
from jedi.models.unet import UNet


class PixelDenoiser(nn.Module):
    """F(c_in * x_sigma, x_{t-3..t} / sigma_data, a_{t-3..t}, c_noise) on 3x64x64 frames (DESIGN.md §5).

    DIAMOND's Atari defaults: conditioning 256, UNet channels [64]*4, depths [2]*4, attention only in the middle.
    """

    def __init__(
        self,
        num_actions: int,
        image_channels: int = 3,
        num_conditioning: int = 4,
        channels: tuple[int, ...] = (64, 64, 64, 64),
        depths: tuple[int, ...] = (2, 2, 2, 2),
        attention: tuple[bool, ...] = (False, False, False, False),
        cond_dim: int = 256,
    ) -> None:
        super().__init__()
        self.condition = ActionNoiseCondition(num_actions, num_conditioning, cond_dim)
        self.conv_in = conv3x3((num_conditioning + 1) * image_channels, channels[0])
        self.unet = UNet(cond_dim, tuple(depths), tuple(channels), tuple(attention))
        self.norm_out = group_norm(channels[0])
        self.conv_out = conv3x3(channels[0], image_channels)
        nn.init.zeros_(self.conv_out.weight)

    def forward(self, x_in: torch.Tensor, c_noise: torch.Tensor, x_cond: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
        """x_in = c_in * x_sigma (B, 3, H, W), c_noise (B,), x_cond (B, n, 3, H, W), actions (B, n) -> F (B, 3, H, W)."""
        cond = self.condition(c_noise, actions)  # (B, cond_dim)
        x = self.conv_in(torch.cat([x_cond.flatten(1, 2), x_in], dim=1))  # (B, channels[0], H, W)
        x = self.unet(x, cond)  # (B, channels[0], H, W)
        return self.conv_out(nn.functional.silu(self.norm_out(x)))  # (B, 3, H, W)
