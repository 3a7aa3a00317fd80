"""JEDI's dynamics: EDM diffusion in the latent space of an encoder trained only by denoising and reward gradients."""

from __future__ import annotations

from typing import Any, Literal

import torch
from torch import nn

from jedi.models.denoiser import DenoiserNet
from jedi.models.dynamics.diffusion_config import DiffusionConfig
from jedi.models.dynamics.diffusion_dynamics import DiffusionDynamics
from jedi.models.encoder import Encoder, soft_clamp, to_pixels

JEDI_DIFFUSION = DiffusionConfig()  # the paper's settings, DiffusionConfig's defaults


class LatentDiffusion(DiffusionDynamics):
    """E (frames -> clamped latents) and the latent denoiser D, trained with the JEDI loss (docs/agent.md).

    Each loss term conditions D on 4 latents of E (with gradient, so E learns through them) and denoises a
    stop-gradient target latent; the second term's newest conditioning latent is, with probability
    `diffusion.random_switch`, D's own one-step prediction instead of E's latent.

    D's network is DIAMOND's UNet at one level without downsampling (`channels`, `depths`, `attention`).
    `encoder_stem` > 1: E's first layer a patchify conv of that stride (off in the paper's setting: 1, a 3x3 conv).
    `output_clamp`: how D's estimates are held inside E's range (-clamp, clamp): "tanh", the paper's C(z) again, or
    "hard", clipped to the range and unchanged inside it (as DIAMOND's pixel D clips to [-1, 1]): C applied to a
    latent that is already C's output shrinks it, by more than a frame's change for |z| near 1.
    Ablation switches: `clamp: null` drops C(z) on E's and D's outputs; `dynamics_grad: false` stops the
    denoising loss at the latents, so E learns from R's loss alone.
    """

    method = "JEDI"

    def __init__(
        self,
        num_actions: int = 18,
        num_conditioning: int = 4,
        encoder_channels: tuple[int, ...] = (32, 32, 32, 16),
        encoder_downsample: tuple[bool, ...] = (True, True, True, False),
        encoder_stem: int = 1,
        clamp: float | None = 3.0,
        output_clamp: Literal["tanh", "hard"] = "tanh",
        channels: tuple[int, ...] = (160,),
        depths: tuple[int, ...] = (1,),
        attention: tuple[bool, ...] = (False,),
        cond_dim: int = 256,
        diffusion: DiffusionConfig = JEDI_DIFFUSION,
        encoder_lr_scale: float = 0.3,
        frame_size: int = 64,
        dynamics_grad: bool = True,
    ) -> None:
        super().__init__(num_conditioning, diffusion)
        self.encoder_channels, self.encoder_downsample = tuple(encoder_channels), tuple(encoder_downsample)
        self.encoder_stem = encoder_stem
        self.encoder = Encoder(3, self.encoder_channels, self.encoder_downsample, clamp, encoder_stem)
        down = encoder_stem * 2 ** sum(bool(d) for d in encoder_downsample)
        self.state_shape = (encoder_channels[-1], frame_size // down, frame_size // down)
        self.denoiser = DenoiserNet(num_actions, encoder_channels[-1], num_conditioning, tuple(channels), tuple(depths),
                                    tuple(attention), cond_dim)
        if output_clamp not in ("tanh", "hard"):
            raise ValueError(f"output_clamp must be 'tanh' or 'hard', got {output_clamp!r}")
        self.clamp, self.output_clamp = clamp, output_clamp
        self.dynamics_grad = dynamics_grad
        self._encoder_lr_scale = encoder_lr_scale

    @property
    def encoder_lr_scale(self) -> float:
        """The paper's 0.3: E learns at 0.3x the rate of the optimizer it is part of."""
        return self._encoder_lr_scale

    def encoder_parameters(self) -> list[nn.Parameter]:
        """E's parameters."""
        return list(self.encoder.parameters())

    def encode(self, obs: torch.Tensor, mask: torch.Tensor | None = None) -> torch.Tensor:
        """uint8 frames (B, L, 3, H, W) -> latents (B, L, 16, 8, 8) in (-clamp, clamp); padding encoded as gray frames."""
        b, length = obs.shape[:2]
        z = self.encoder(to_pixels(obs, mask).flatten(0, 1))  # (B L, C, h, w)
        return z.view(b, length, *z.shape[1:])

    def clamp_output(self, z: torch.Tensor) -> torch.Tensor:
        """C(z) = s tanh(z / s) like E's output, or z clipped to [-s, s] (`output_clamp`); the identity with `clamp: null`."""
        if self.clamp is None:
            return z
        return soft_clamp(z, self.clamp) if self.output_clamp == "tanh" else z.clamp(-self.clamp, self.clamp)

    def for_dynamics(self, z: torch.Tensor) -> torch.Tensor:
        """E's latents as the JEDI loss sees them: with gradient into E unless `dynamics_grad` is off."""
        return z if self.dynamics_grad else z.detach()

    def loss(self, batch: dict[str, Any]) -> tuple[torch.Tensor, dict[str, float]]:
        """The JEDI loss on segments of n + k frames: k terms, each denoising frame n + i from the n before it."""
        return self.sequence_loss(self.for_dynamics(self.encode(batch["obs"], batch["mask_obs"])), batch)
