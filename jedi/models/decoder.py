"""A pixel decoder for the decoder ablation: E's layers mirrored, latents -> frames in [-1, 1]."""

from __future__ import annotations

import torch
from torch import nn

from jedi.models.blocks import SmallResBlock, conv3x3, group_norm


class Decoder(nn.Module):
    """Per level, in reverse order of the encoder: a SmallResBlock, then a nearest 2x upsampling where E pooled.

    The defaults invert E's (32, 32, 32, 16) levels with pools after the first three: 16x8x8 -> 3x64x64. An E
    with a patchify `stem` (kernel = stride = `stem`) is inverted by its mirror: the output conv gives each pixel of a
    `stem` x `stem` patch its own channels, which a pixel shuffle (depth to space) puts in place, so the probe can draw
    detail inside a patch (a nearest upsampling would give the patch's inner pixels one value).
    """

    def __init__(self, encoder_channels: tuple[int, ...] = (32, 32, 32, 16),
                 encoder_downsample: tuple[bool, ...] = (True, True, True, False), out_channels: int = 3,
                 stem: int = 1) -> None:
        super().__init__()
        channels = tuple(reversed(encoder_channels))
        layers: list[nn.Module] = []
        for c_in, c_out, up in zip(channels, (*channels[1:], channels[-1]), reversed(encoder_downsample), strict=True):
            layers.append(SmallResBlock(c_in, c_out))
            if up:
                layers.append(nn.Upsample(scale_factor=2.0, mode="nearest"))
        layers += [group_norm(channels[-1]), nn.SiLU(), conv3x3(channels[-1], out_channels * stem**2)]
        if stem > 1:
            layers.append(nn.PixelShuffle(stem))  # (B, 3 * stem^2, h, w) -> (B, 3, stem * h, stem * w)
        self.net = nn.Sequential(*layers)

    def forward(self, z: torch.Tensor) -> torch.Tensor:
        """(B, 16, 8, 8) latents -> (B, 3, 64, 64) reconstructed pixels."""
        return self.net(z)
