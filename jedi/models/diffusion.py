"""EDM (Karras et al., 2022) in one place, used by every diffusion model of the project.

Preconditioning (c_in, c_skip, c_out, c_noise), the training sigma distribution, the Karras sigma schedule and
the Euler / Heun samplers with S_churn. Names follow the paper: the network F_x is wrapped into the denoiser
D_x(x; sigma) = c_skip(sigma) * x + c_out(sigma) * F_x(c_in(sigma) * x; c_noise(sigma)).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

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
        """sigma * sigma_d / sqrt(sigma^2 + sigma_d^2)."""
        return sigma * self.sigma_data / (sigma**2 + self.sigma_data**2).sqrt()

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
    `offset_by_sigma` is this project's earlier form, not DIAMOND's: the offset scaled by sigma and the
    preconditioning at sigma (the Catch runs in docs/catch.md before 2026-12-15 were measured with it).
    """

    p_mean: float = -0.4
    p_std: float = 1.2
    sigma_min: float = 2e-3
    sigma_max: float = 20.0
    offset_noise: float = 0.3
    offset_by_sigma: bool = False

    def sample_sigma(self, n: int, device: torch.device | str = "cpu", generator: torch.Generator | None = None) -> torch.Tensor:
        """(n,) training noise levels."""
        log_sigma = torch.randn(n, device=device, generator=generator) * self.p_std + self.p_mean  # (n,)
        return log_sigma.exp().clamp(self.sigma_min, self.sigma_max)

    def add_noise(self, x0: torch.Tensor, sigma: torch.Tensor, generator: torch.Generator | None = None) -> torch.Tensor:
        """x_sigma = x0 + offset_noise * per-channel eps + sigma * eps; x0: (B, C, H, W), sigma: (B,)."""
        eps = torch.randn(x0.shape, device=x0.device, generator=generator)  # (B, C, H, W)
        offset = self.offset_noise * torch.randn((*x0.shape[:2], 1, 1), device=x0.device, generator=generator)  # (B, C, 1, 1)
        s = sigma.view(-1, 1, 1, 1)
        return x0 + s * (eps + offset) if self.offset_by_sigma else x0 + offset + s * eps

    def total_sigma(self, sigma: torch.Tensor) -> torch.Tensor:
        """The noise level the preconditioning sees: sqrt(sigma^2 + offset_noise^2) (sigma with offset_by_sigma)."""
        return sigma if self.offset_by_sigma else (sigma**2 + self.offset_noise**2).sqrt()


def karras_sigmas(num_steps: int, sigma_min: float = 2e-3, sigma_max: float = 5.0, rho: float = 7.0) -> torch.Tensor:
    """The Karras schedule from sigma_max down to sigma_min in `num_steps` levels, then 0: (num_steps + 1,)."""
    if num_steps < 1:
        raise ValueError(f"num_steps must be >= 1, got {num_steps}")
    ramp = torch.linspace(0, 1, num_steps, dtype=torch.float64)  # (num_steps,)
    inv_rho_min, inv_rho_max = sigma_min ** (1 / rho), sigma_max ** (1 / rho)
    sigmas = (inv_rho_max + ramp * (inv_rho_min - inv_rho_max)) ** rho  # (num_steps,)
    return torch.cat([sigmas, sigmas.new_zeros(1)]).float()


@dataclass(frozen=True)
class Sampler:
    """EDM's stochastic sampler (Algorithm 2) with Euler or Heun steps; S_churn = 0 makes it deterministic."""

    num_steps: int = 3
    sigma_min: float = 2e-3
    sigma_max: float = 5.0
    rho: float = 7.0
    order: int = 1  # 1: Euler, 2: Heun
    s_churn: float = 0.0
    s_tmin: float = 0.0
    s_tmax: float = math.inf
    s_noise: float = 1.0

    def sample(self, denoise: Denoise, x: torch.Tensor, generator: torch.Generator | None = None) -> torch.Tensor:
        """Denoise pure noise x (already scaled by sigma_max) to a sample; denoise(x, sigma (B,)) -> D_x."""
        if self.order not in (1, 2):
            raise ValueError(f"order must be 1 (Euler) or 2 (Heun), got {self.order}")
        sigmas = karras_sigmas(self.num_steps, self.sigma_min, self.sigma_max, self.rho).to(x.device)  # (num_steps + 1,)
        gamma_max = min(self.s_churn / self.num_steps, math.sqrt(2) - 1)
        batch = x.shape[0]
        for sigma, sigma_next in zip(sigmas[:-1], sigmas[1:], strict=True):
            gamma = gamma_max if self.s_tmin <= sigma <= self.s_tmax else 0.0
            sigma_hat = sigma * (1 + gamma)
            if gamma > 0:
                eps = torch.randn(x.shape, device=x.device, generator=generator) * self.s_noise
                x = x + eps * (sigma_hat**2 - sigma**2).sqrt()
            d = (x - denoise(x, sigma_hat.expand(batch))) / sigma_hat
            x_next = x + (sigma_next - sigma_hat) * d
            if self.order == 2 and sigma_next > 0:
                d_next = (x_next - denoise(x_next, sigma_next.expand(batch))) / sigma_next
                x_next = x + (sigma_next - sigma_hat) * (d + d_next) / 2
            x = x_next
        return x

    def initial_noise(self, shape: tuple[int, ...], device: torch.device | str = "cpu",
                      generator: torch.Generator | None = None) -> torch.Tensor:
        """Gaussian noise at sigma_max, the sampler's starting point."""
        return torch.randn(shape, device=device, generator=generator) * self.sigma_max
