"""Shared network blocks (DIAMOND's conventions): group norms, residual blocks, adaptive group norm, Fourier features."""

from __future__ import annotations

import math

import torch
from torch import nn

GN_GROUP_SIZE = 32  # channels per group
GN_EPS = 1e-5


def group_norm(channels: int) -> nn.GroupNorm:
    """GroupNorm with max(1, channels // 32) groups, eps 1e-5."""
    return nn.GroupNorm(max(1, channels // GN_GROUP_SIZE), channels, eps=GN_EPS)


def conv3x3(in_channels: int, out_channels: int) -> nn.Conv2d:
    """A 3x3 convolution that keeps the spatial size."""
    return nn.Conv2d(in_channels, out_channels, kernel_size=3, padding=1)


class SmallResBlock(nn.Module):
    """x -> skip(x) + conv3x3(SiLU(GroupNorm(x))); the skip is a 1x1 projection when the channels change."""

    def __init__(self, in_channels: int, out_channels: int) -> None:
        super().__init__()
        self.f = nn.Sequential(group_norm(in_channels), nn.SiLU(), conv3x3(in_channels, out_channels))
        self.skip = nn.Identity() if in_channels == out_channels else nn.Conv2d(in_channels, out_channels, 1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """(B, C_in, H, W) -> (B, C_out, H, W)."""
        return self.skip(x) + self.f(x)


class AdaGroupNorm(nn.Module):
    """GroupNorm then x * (1 + scale) + shift, scale and shift a linear function of a conditioning vector."""

    def __init__(self, channels: int, cond_dim: int) -> None:
        super().__init__()
        self.norm = nn.GroupNorm(max(1, channels // GN_GROUP_SIZE), channels, eps=GN_EPS, affine=False)
        self.linear = nn.Linear(cond_dim, 2 * channels)

    def forward(self, x: torch.Tensor, cond: torch.Tensor) -> torch.Tensor:
        """x: (B, C, H, W), cond: (B, cond_dim) -> (B, C, H, W)."""
        scale, shift = self.linear(cond)[:, :, None, None].chunk(2, dim=1)  # (B, C, 1, 1) each
        return self.norm(x) * (1 + scale) + shift


class ResBlock(nn.Module):
    """AdaGN -> SiLU -> conv3x3 -> AdaGN -> SiLU -> conv3x3 (zero-initialised), plus the (projected) input."""

    def __init__(self, in_channels: int, out_channels: int, cond_dim: int) -> None:
        super().__init__()
        self.norm1 = AdaGroupNorm(in_channels, cond_dim)
        self.conv1 = conv3x3(in_channels, out_channels)
        self.norm2 = AdaGroupNorm(out_channels, cond_dim)
        self.conv2 = conv3x3(out_channels, out_channels)
        nn.init.zeros_(self.conv2.weight)
        nn.init.zeros_(self.conv2.bias)
        self.skip = nn.Identity() if in_channels == out_channels else nn.Conv2d(in_channels, out_channels, 1)

    def forward(self, x: torch.Tensor, cond: torch.Tensor) -> torch.Tensor:
        """x: (B, C_in, H, W), cond: (B, cond_dim) -> (B, C_out, H, W)."""
        h = self.conv1(nn.functional.silu(self.norm1(x, cond)))  # (B, C_out, H, W)
        h = self.conv2(nn.functional.silu(self.norm2(h, cond)))  # (B, C_out, H, W)
        return self.skip(x) + h


class FourierFeatures(nn.Module):
    """[cos(2 pi w x), sin(2 pi w x)] with fixed random frequencies w ~ N(0, 1): (B,) -> (B, dim)."""

    def __init__(self, dim: int) -> None:
        super().__init__()
        if dim % 2:
            raise ValueError(f"FourierFeatures needs an even dim, got {dim}")
        self.register_buffer("weight", torch.randn(1, dim // 2))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """(B,) -> (B, dim)."""
        f = 2 * math.pi * x[:, None] @ self.weight  # (B, dim / 2)
        return torch.cat([f.cos(), f.sin()], dim=-1)
