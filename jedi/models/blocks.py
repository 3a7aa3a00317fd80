"""Shared network blocks (DIAMOND's conventions): group norms, residual blocks, adaptive group norm, Fourier features."""

from __future__ import annotations

import math

import torch
from torch import nn

from jedi.models.precision import float32_region

GN_GROUP_SIZE = 32  # channels per group
GN_EPS = 1e-5
ATTN_HEAD_DIM = 8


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
        self.f = nn.Sequential(group_norm(in_channels), nn.SiLU(inplace=True), conv3x3(in_channels, out_channels))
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


class SelfAttention2d(nn.Module):
    """Multi-head self-attention over the H x W positions (head dim 8), zero-initialised output projection.

    As in DIAMOND's code, the residual is added to the normalised input, not to the input itself, and the
    attention is computed as softmax(q k^T / sqrt(d)) v in that order of operations (DIAMOND's numbers).
    """

    def __init__(self, channels: int, head_dim: int = ATTN_HEAD_DIM) -> None:
        super().__init__()
        self.heads = max(1, channels // head_dim)
        if channels % self.heads:
            raise ValueError(f"channels {channels} must be divisible by the number of heads {self.heads}")
        self.norm = group_norm(channels)
        self.qkv = nn.Conv2d(channels, 3 * channels, 1)
        self.out = nn.Conv2d(channels, channels, 1)
        nn.init.zeros_(self.out.weight)
        nn.init.zeros_(self.out.bias)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """(B, C, H, W) -> (B, C, H, W)."""
        b, c, h, w = x.shape
        x = self.norm(x)
        qkv = self.qkv(x).view(b, 3 * self.heads, c // self.heads, h * w).transpose(2, 3)  # (B, 3 heads, HW, C/heads)
        q, k, v = qkv.contiguous().chunk(3, dim=1)  # (B, heads, HW, C/heads) each
        att = (q @ k.transpose(-2, -1)) / math.sqrt(k.shape[-1])  # (B, heads, HW, HW)
        y = att.softmax(dim=-1) @ v  # (B, heads, HW, C/heads)
        return x + self.out(y.transpose(2, 3).reshape(b, c, h, w))


class Downsample(nn.Module):
    """A stride-2 3x3 convolution (orthogonal init): (B, C, H, W) -> (B, C, H/2, W/2)."""

    def __init__(self, channels: int) -> None:
        super().__init__()
        self.conv = nn.Conv2d(channels, channels, kernel_size=3, stride=2, padding=1)
        nn.init.orthogonal_(self.conv.weight)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """(B, C, H, W) -> (B, C, H/2, W/2)."""
        return self.conv(x)


class Upsample(nn.Module):
    """Nearest 2x upsampling then a 3x3 convolution: (B, C, H, W) -> (B, C, 2H, 2W)."""

    def __init__(self, channels: int) -> None:
        super().__init__()
        self.conv = conv3x3(channels, channels)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """(B, C, H, W) -> (B, C, 2H, 2W)."""
        return self.conv(nn.functional.interpolate(x, scale_factor=2.0, mode="nearest"))


class ResBlock(nn.Module):
    """AdaGN -> SiLU -> conv3x3 -> AdaGN -> SiLU -> conv3x3 (zero-initialised weight), plus the (projected) input.

    `attention=True` follows the block with self-attention (DIAMOND's UNet middle and R's last blocks).
    """

    def __init__(self, in_channels: int, out_channels: int, cond_dim: int, attention: bool = False) -> None:
        super().__init__()
        self.norm1 = AdaGroupNorm(in_channels, cond_dim)
        self.conv1 = conv3x3(in_channels, out_channels)
        self.norm2 = AdaGroupNorm(out_channels, cond_dim)
        self.conv2 = conv3x3(out_channels, out_channels)
        nn.init.zeros_(self.conv2.weight)
        self.skip = nn.Identity() if in_channels == out_channels else nn.Conv2d(in_channels, out_channels, 1)
        self.attention = SelfAttention2d(out_channels) if attention else nn.Identity()

    def forward(self, x: torch.Tensor, cond: torch.Tensor) -> torch.Tensor:
        """x: (B, C_in, H, W), cond: (B, cond_dim) -> (B, C_out, H, W)."""
        h = self.conv1(nn.functional.silu(self.norm1(x, cond)))  # (B, C_out, H, W)
        h = self.conv2(nn.functional.silu(self.norm2(h, cond)))  # (B, C_out, H, W)
        return self.attention(self.skip(x) + h)


class FourierFeatures(nn.Module):
    """[cos(2 pi w x), sin(2 pi w x)] with fixed random frequencies w ~ N(0, 1): (B,) -> (B, dim), in float32.

    Outside autocast: a bfloat16 product 2 pi w x would shift the phases by up to 0.1 rad (docs/training.md).
    """

    def __init__(self, dim: int) -> None:
        super().__init__()
        if dim % 2:
            raise ValueError(f"FourierFeatures needs an even dim, got {dim}")
        self.register_buffer("weight", torch.randn(1, dim // 2))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """(B,) -> (B, dim)."""
        with float32_region(x):
            f = 2 * math.pi * x.float()[:, None] @ self.weight  # (B, dim / 2)
            return torch.cat([f.cos(), f.sin()], dim=-1)


def init_lstm(lstm: nn.LSTM | nn.LSTMCell) -> None:
    """DIAMOND's LSTM init: Xavier-uniform input weights, orthogonal recurrent weights, zero biases, forget bias 1."""
    for name, p in lstm.named_parameters():
        if "weight_ih" in name:
            nn.init.xavier_uniform_(p.data)
        elif "weight_hh" in name:
            nn.init.orthogonal_(p.data)
        elif "bias" in name:
            p.data.zero_()
            if "bias_ih" in name:
                n = p.shape[0]
                p.data[n // 4:n // 2] = 1.0  # the forget gate's slice of (input, forget, cell, output)
