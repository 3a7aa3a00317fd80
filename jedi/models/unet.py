"""DIAMOND's UNet (docs/ablations.md): residual levels with skip concatenation and an attention middle, AdaGN throughout."""

from __future__ import annotations

import math

import torch
from torch import nn

from jedi.models.blocks import Downsample, ResBlock, Upsample


class UNet(nn.Module):
    """Down path: depths[i] blocks per level, a stride-2 conv between levels; 2 attention blocks in the middle;
    up path: depths[i] + 1 blocks per level, each concatenating a skip from the down path, nearest upsampling.
    """

    def __init__(self, cond_dim: int, depths: tuple[int, ...] = (2, 2, 2, 2), channels: tuple[int, ...] = (64, 64, 64, 64),
                 attention: tuple[bool, ...] = (False, False, False, False)) -> None:
        super().__init__()
        if not len(depths) == len(channels) == len(attention):
            raise ValueError(f"depths {depths}, channels {channels} and attention {attention} need one entry per level")
        self.num_down = len(channels) - 1
        down, up = [], []
        for i, (n, c2, attn) in enumerate(zip(depths, channels, attention, strict=True)):
            c1 = channels[max(0, i - 1)]
            down.append(nn.ModuleList(ResBlock(c_in, c2, cond_dim, attn) for c_in in [c1] + [c2] * (n - 1)))
            ins, outs = [2 * c2] * n + [c1 + c2], [c2] * n + [c1]
            up.append(nn.ModuleList(ResBlock(c_in, c_out, cond_dim, attn) for c_in, c_out in zip(ins, outs, strict=True)))
        self.down_blocks = nn.ModuleList(down)
        self.up_blocks = nn.ModuleList(reversed(up))
        self.mid_blocks = nn.ModuleList(ResBlock(channels[-1], channels[-1], cond_dim, True) for _ in range(2))
        self.downsamples = nn.ModuleList([nn.Identity(), *(Downsample(c) for c in channels[:-1])])
        self.upsamples = nn.ModuleList([nn.Identity(), *(Upsample(c) for c in reversed(channels[:-1]))])

    def forward(self, x: torch.Tensor, cond: torch.Tensor) -> torch.Tensor:
        """x (B, channels[0], H, W), cond (B, cond_dim) -> (B, channels[0], H, W); H, W padded to a multiple of 2^levels."""
        h, w = x.shape[-2:]
        k = 2**self.num_down
        x = nn.functional.pad(x, (0, math.ceil(w / k) * k - w, 0, math.ceil(h / k) * k - h))  # (B, C, H', W')
        skips: list[list[torch.Tensor]] = []
        for blocks, down in zip(self.down_blocks, self.downsamples, strict=True):
            x = down(x)  # (B, C_i, H / 2^i, W / 2^i)
            level = [x]
            for block in blocks:
                x = block(x, cond)
                level.append(x)
            skips.append(level)
        for block in self.mid_blocks:
            x = block(x, cond)  # (B, C_last, H / 2^levels, W / 2^levels)
        for blocks, up, level in zip(self.up_blocks, self.upsamples, reversed(skips), strict=True):
            x = up(x)
            for block, skip in zip(blocks, reversed(level), strict=True):
                x = block(torch.cat([x, skip], dim=1), cond)  # (B, C_out, h_i, w_i)
        return x[..., :h, :w]
