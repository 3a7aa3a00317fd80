"""DIAMOND's dynamics, the paper's baseline: EDM diffusion directly on 3x64x64 frames (docs/ablations.md)."""

from __future__ import annotations

import torch

from jedi.models.denoiser import DenoiserNet
from jedi.models.dynamics.diffusion_config import DiffusionConfig
from jedi.models.dynamics.diffusion_dynamics import DiffusionDynamics
from jedi.models.encoder import to_pixels


def quantize(frames: torch.Tensor) -> torch.Tensor:
    """Pixels in [-1, 1] rounded down to the 256 levels of a uint8 frame, as DIAMOND feeds its predictions back."""
    return frames.clamp(-1, 1).add(1).div(2).mul(255).floor().div(255).mul(2).sub(1)


DIAMOND_DIFFUSION = DiffusionConfig(sigma_data=0.5, random_switch=1.0)  # pixels in [-1, 1]; the switch always taken


class PixelDiffusion(DiffusionDynamics):
    """The state is the frame itself (pixels in [-1, 1], no encoder); D is DIAMOND's UNet denoiser (4.41M parameters).

    DIAMOND's training: the second term always (`diffusion.random_switch` 1) conditions on the first term's prediction,
    detached, clamped to [-1, 1] and quantized to 8 bits; sampling quantizes every denoised estimate the same way.
    `quantize` truncates toward zero, as DIAMOND's `.byte()` does.
    """

    method = "PixelDiffusion"

    def __init__(
        self,
        num_actions: int = 18,
        num_conditioning: int = 4,
        channels: tuple[int, ...] = (64, 64, 64, 64),
        depths: tuple[int, ...] = (2, 2, 2, 2),
        attention: tuple[bool, ...] = (False, False, False, False),
        cond_dim: int = 256,
        diffusion: DiffusionConfig = DIAMOND_DIFFUSION,
        frame_size: int = 64,
    ) -> None:
        super().__init__(num_conditioning, diffusion)
        self.state_shape = (3, frame_size, frame_size)
        self.denoiser = DenoiserNet(num_actions, 3, num_conditioning, tuple(channels), tuple(depths), tuple(attention),
                                    cond_dim)

    def encode(self, obs: torch.Tensor, mask: torch.Tensor | None = None) -> torch.Tensor:
        """uint8 frames (B, L, 3, H, W) -> pixels in [-1, 1], same shape (no parameters); padding is 0 (gray)."""
        return to_pixels(obs, mask)

    def clamp_output(self, x: torch.Tensor) -> torch.Tensor:
        """DIAMOND's wrap of every denoised estimate: clamped to [-1, 1] and quantized to 8 bits (no gradient)."""
        return quantize(x)
