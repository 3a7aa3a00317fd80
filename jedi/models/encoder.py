"""JEDI's encoder E: DIAMOND's actor-critic encoder transplanted, frames -> clamped 16x8x8 latents (docs/agent.md)."""

from __future__ import annotations

import torch
from torch import nn

from jedi.models.blocks import SmallResBlock, conv3x3


def soft_clamp(z: torch.Tensor, s: float) -> torch.Tensor:
    """C(z) = s * tanh(z / s): about the identity near 0, always within [-s, s] (float tanh saturates at 1)."""
    return s * torch.tanh(z / s)


def to_pixels(obs: torch.Tensor, mask: torch.Tensor | None = None) -> torch.Tensor:
    """uint8 frames (B, L, 3, H, W) in [0, 255] -> float pixels in [-1, 1]; padding (mask (B, L) false) -> 0.

    Padded frames are mid-gray, 0 in [-1, 1], as DIAMOND zero-pads segments of frames held in [-1, 1].
    """
    pixels = obs.float().div(255).mul(2).sub(1)
    return pixels if mask is None else pixels * mask[(...,) + (None,) * (obs.dim() - mask.dim())]


class Encoder(nn.Module):
    """A 3x3 conv to channels[0], then per level one SmallResBlock and, where `downsample`, a 2x max-pool.

    The defaults map 3x64x64 pixels in [-1, 1] to 16x8x8 latents; `clamp` is s of C(z) (None: no clamp).
    `stem` > 1 makes the first layer a patchify conv (kernel = stride = `stem`, as ViT's patch embedding, cf. the
    Nature CNN's 8x8 stride-4 first conv), so the levels run at 1/stem of the frame's size.
    """

    def __init__(
        self,
        in_channels: int = 3,
        channels: tuple[int, ...] = (32, 32, 32, 16),
        downsample: tuple[bool, ...] = (True, True, True, False),
        clamp: float | None = 3.0,
        stem: int = 1,
    ) -> None:
        super().__init__()
        if len(channels) != len(downsample):
            raise ValueError(f"channels {channels} and downsample {downsample} need one entry per level")
        if stem < 1:
            raise ValueError(f"the encoder's stem stride must be >= 1, got {stem}")
        first = conv3x3(in_channels, channels[0]) if stem == 1 else nn.Conv2d(in_channels, channels[0], stem, stride=stem)
        layers: list[nn.Module] = [first]
        for c_in, c_out, down in zip((channels[0], *channels[:-1]), channels, downsample, strict=True):
            layers.append(SmallResBlock(c_in, c_out))
            if down:
                layers.append(nn.MaxPool2d(2))
        self.net = nn.Sequential(*layers)
        self.clamp = clamp

    def forward(self, pixels: torch.Tensor) -> torch.Tensor:
        """(B, 3, 64, 64) pixels in [-1, 1] -> (B, 16, 8, 8) latents z, float32 under autocast too (they are states)."""
        z = self.net(pixels).float()  # (B, 16, 8, 8)
        return z if self.clamp is None else soft_clamp(z, self.clamp)
