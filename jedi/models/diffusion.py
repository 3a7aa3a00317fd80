"""EDM (Karras et al., 2022) in one place, used by every diffusion model of the project.

Preconditioning (c_in, c_skip, c_out, c_noise), the training sigma distribution, the Karras sigma schedule and
the Euler / Heun samplers with S_churn. Names follow the paper: the network F_x is wrapped into the denoiser
D_x(x; sigma) = c_skip(sigma) * x + c_out(sigma) * F_x(c_in(sigma) * x; c_noise(sigma)). Every formula is
written in the order of operations of DIAMOND's `Denoiser` and `DiffusionSampler`, so the numbers match its code.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Literal

import torch

Denoise = Callable[[torch.Tensor, torch.Tensor], torch.Tensor]  # (x_sigma, sigma) -> D_x, the denoised estimate


@dataclass(frozen=True)
class EDMPrecond:
    """EDM's preconditioning for data of standard deviation `sigma_data`; sigma is a tensor broadcastable to x."""

    sigma_data: float = 1.0

    def c_skip(self, sigma: torch.Tensor) -> torch.Tensor:
        """sigma_d^2 / (sigma^2 + sigma_d^2)."""
        return self.sigma_data**2 / (sigma**2 + self.sigma_data**2)

    def c_out(self, sigma: torch.Tensor) -> torch.Tensor:
        """sigma * sigma_d / sqrt(sigma^2 + sigma_d^2), computed as sigma * sqrt(c_skip) (DIAMOND)."""
        return sigma * self.c_skip(sigma).sqrt()

    def c_in(self, sigma: torch.Tensor) -> torch.Tensor:
        """1 / sqrt(sigma^2 + sigma_d^2)."""
        return 1 / (sigma**2 + self.sigma_data**2).sqrt()

    @staticmethod
    def c_noise(sigma: torch.Tensor) -> torch.Tensor:
        """ln(sigma) / 4."""
        return sigma.log() / 4

    def target(self, x0: torch.Tensor, x_sigma: torch.Tensor, sigma: torch.Tensor) -> torch.Tensor:
        """What F_x regresses: (x0 - c_skip * x_sigma) / c_out (an MSE on it is EDM's weighted loss)."""
        return (x0 - self.c_skip(sigma) * x_sigma) / self.c_out(sigma)

    def denoised(self, x_sigma: torch.Tensor, sigma: torch.Tensor, f_x: torch.Tensor) -> torch.Tensor:
        """D_x = c_skip * x_sigma + c_out * F_x."""
        return self.c_skip(sigma) * x_sigma + self.c_out(sigma) * f_x


@dataclass(frozen=True)
class TrainingNoise:
    """Training sigma: log sigma ~ N(p_mean, p_std^2) clipped to [sigma_min, sigma_max]; per-channel offset noise.

    DIAMOND's offset noise: x_sigma = x0 + offset_noise * per-channel eps + sigma * eps, preconditioned at the
    total noise level sqrt(sigma^2 + offset_noise^2) (`total_sigma`), in training and in sampling alike.
    """

    p_mean: float = -0.4
    p_std: float = 1.2
    sigma_min: float = 2e-3
    sigma_max: float = 20.0
    offset_noise: float = 0.3

    def sample_sigma(self, n: int, device: torch.device | str = "cpu", generator: torch.Generator | None = None) -> torch.Tensor:
        """(n,) training noise levels."""
        log_sigma = torch.randn(n, device=device, generator=generator) * self.p_std + self.p_mean  # (n,)
        return log_sigma.exp().clamp(self.sigma_min, self.sigma_max)

    def add_noise(self, x0: torch.Tensor, sigma: torch.Tensor, generator: torch.Generator | None = None) -> torch.Tensor:
        """x_sigma = x0 + offset_noise * per-channel eps + sigma * eps; x0: (B, C, H, W), sigma: (B,).

        The offset is drawn before eps, as DIAMOND's `apply_noise` draws them, so a seeded run draws its numbers.
        """
        offset = self.offset_noise * torch.randn((*x0.shape[:2], 1, 1), device=x0.device, generator=generator)  # (B, C, 1, 1)
        eps = torch.randn(x0.shape, device=x0.device, generator=generator)  # (B, C, H, W)
        return x0 + offset + eps * sigma.view(-1, 1, 1, 1)

    def total_sigma(self, sigma: torch.Tensor) -> torch.Tensor:
        """The noise level the preconditioning sees: sqrt(sigma^2 + offset_noise^2)."""
        return (sigma**2 + self.offset_noise**2).sqrt()


def karras_sigmas(num_steps: int, sigma_min: float = 2e-3, sigma_max: float = 5.0, rho: float = 7.0) -> torch.Tensor:
    """The Karras schedule from sigma_max down to sigma_min in `num_steps` levels, then 0: (num_steps + 1,)."""
    if num_steps < 1:
        raise ValueError(f"num_steps must be >= 1, got {num_steps}")
    ramp = torch.linspace(0, 1, num_steps)  # (num_steps,) float32, as DIAMOND's build_sigmas
    inv_rho_min, inv_rho_max = sigma_min ** (1 / rho), sigma_max ** (1 / rho)
    sigmas = (inv_rho_max + ramp * (inv_rho_min - inv_rho_max)) ** rho  # (num_steps,)
    return torch.cat([sigmas, sigmas.new_zeros(1)])


SamplerForm = Literal["diamond", "edm"]


@dataclass(frozen=True)
class Sampler:
    """The Euler / Heun sampler with S_churn of DIAMOND's `DiffusionSampler` (default) or of EDM's Algorithm 2.

    `form="diamond"`, what the paper ran: sampling starts from unscaled N(0, 1) noise, and with churn the
    denoiser is called at sigma while the Euler slope divides by sigma_hat = sigma (1 + gamma).
    `form="edm"`, the textbook: N(0, sigma_max^2) start, the denoiser called at sigma_hat. With S_churn = 0 the
    two differ only in the start's scale. The schedule ends with sigma = 0, so the last step returns D's estimate.
    """

    num_steps: int = 3
    sigma_min: float = 2e-3
    sigma_max: float = 5.0
    rho: float = 7.0
    order: int = 1  # 1: Euler, 2: Heun
    s_churn: float = 0.0
    s_tmin: float = 0.0
    s_tmax: float = math.inf
    s_noise: float = 1.0
    form: SamplerForm = "diamond"

    def __post_init__(self) -> None:
        if self.num_steps < 1 or not 0 < self.sigma_min < self.sigma_max:
            raise ValueError(f"the sampler needs num_steps >= 1 and 0 < sigma_min < sigma_max, got {self.num_steps}, "
                             f"{self.sigma_min}, {self.sigma_max}")
        if self.order not in (1, 2):
            raise ValueError(f"order must be 1 (Euler) or 2 (Heun), got {self.order}")
        if self.form not in ("diamond", "edm"):
            raise ValueError(f"sampler form must be 'diamond' or 'edm', got {self.form!r}")

    def sample(self, denoise: Denoise, x: torch.Tensor, generator: torch.Generator | None = None) -> torch.Tensor:
        """Denoise the starting noise x (`initial_noise`) to a sample; denoise(x, sigma (B,)) -> D_x."""
        sigmas = karras_sigmas(self.num_steps, self.sigma_min, self.sigma_max, self.rho).to(x.device)  # (num_steps + 1,)
        gamma_max = min(self.s_churn / self.num_steps, math.sqrt(2) - 1)
        batch = x.shape[0]
        for sigma, sigma_next in zip(sigmas[:-1], sigmas[1:], strict=True):
            gamma = gamma_max if self.s_tmin <= sigma <= self.s_tmax else 0.0
            sigma_hat = sigma * (gamma + 1)
            if gamma > 0:
                eps = torch.randn(x.shape, device=x.device, generator=generator) * self.s_noise
                x = x + eps * (sigma_hat**2 - sigma**2) ** 0.5
            sigma_call = sigma if self.form == "diamond" else sigma_hat
            d = (x - denoise(x, sigma_call.expand(batch))) / sigma_hat
            dt = sigma_next - sigma_hat
            if self.order == 1 or sigma_next == 0:
                x = x + d * dt
            else:
                x_2 = x + d * dt
                d_2 = (x_2 - denoise(x_2, sigma_next.expand(batch))) / sigma_next
                x = x + (d + d_2) / 2 * dt
        return x

    def initial_noise(self, shape: tuple[int, ...], device: torch.device | str = "cpu",
                      generator: torch.Generator | None = None) -> torch.Tensor:
        """The sampler's starting point: N(0, 1) noise (DIAMOND), or N(0, sigma_max^2) with `form="edm"`."""
        x = torch.randn(shape, device=device, generator=generator)
        return x if self.form == "diamond" else x * self.sigma_max
