"""What JEDI's latent diffusion and DIAMOND's pixel diffusion share: EDM training terms, the switch, sampling."""

from __future__ import annotations

import random
from abc import abstractmethod
from typing import Any

import torch

from jedi.models.dynamics.base import Dynamics
from jedi.models.dynamics.diffusion_config import DiffusionConfig


def masked_mse(prediction: torch.Tensor, target: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    """Mean squared error over the samples (B, ...) where mask (B,) is true."""
    per_sample = (prediction - target).pow(2).flatten(1).mean(1)  # (B,)
    return (per_sample * mask).sum() / mask.sum().clamp(min=1)


class DiffusionDynamics(Dynamics):
    """An EDM denoiser D over states, trained on segments of n + k states with k loss terms.

    Term i denoises state n + i (stop-gradient target) from the n states before it. After each term but the
    last, with probability `random_switch` the newest conditioning state of the next term is D's one-step
    prediction, detached (DIAMOND's autoregressive step, whose prediction is computed without gradient), instead
    of the real state: 0.5 for JEDI, 1 (always) for DIAMOND. Subclasses give the states (`encode`), the network F
    (`self.denoiser`, called with c_in x_sigma, c_noise, the conditioning states / sigma_data and the actions) and
    the output range (`clamp_output`). The EDM and sampler settings are one `DiffusionConfig`.

    D works in diffusion units: (state - base) / `state_scale`, where base is 0, or the newest conditioning state
    with `residual` (D then draws the change from it). The defaults (1, off) are the identity, the paper's D.
    F sees the conditioning states divided by `cond_scale` (default sigma_data * state_scale: the paper's
    x_cond / sigma_data); with `residual`, the change's scale is not the states', so it is set apart.
    """

    def __init__(self, num_conditioning: int, diffusion: DiffusionConfig) -> None:
        super().__init__()
        self.num_conditioning = num_conditioning
        self.precond = diffusion.precond()
        self.noise = diffusion.training_noise()
        self.sampler = diffusion.sampler()
        self.random_switch = diffusion.random_switch
        self.state_scale, self.residual = diffusion.state_scale, diffusion.residual
        self.cond_scale = diffusion.cond_scale or diffusion.sigma_data * diffusion.state_scale

    def to_diffusion(self, x: torch.Tensor, x_cond: torch.Tensor) -> torch.Tensor:
        """States (B, *S) in D's units, given the conditioning states (B, n, *S)."""
        if self.residual:
            x = x - x_cond[:, -1]  # (B, *S)
        return x if self.state_scale == 1.0 else x / self.state_scale

    def from_diffusion(self, y: torch.Tensor, x_cond: torch.Tensor) -> torch.Tensor:
        """D's units (B, *S) back to states: `to_diffusion`'s inverse."""
        x = y if self.state_scale == 1.0 else y * self.state_scale
        return x + x_cond[:, -1] if self.residual else x

    def network(self, x_sigma: torch.Tensor, sigma: torch.Tensor, x_cond: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
        """F's output for x_sigma (B, *S) in D's units at total noise levels sigma (B,), conditioned on states
        (B, n, *S) and actions (B, n)."""
        s = sigma.view(-1, 1, 1, 1)
        x_cond = x_cond / self.cond_scale  # (B, n, *S)
        return self.denoiser(self.precond.c_in(s) * x_sigma, self.precond.c_noise(sigma), x_cond, actions)

    def clamped(self, y: torch.Tensor, x_cond: torch.Tensor) -> torch.Tensor:
        """A denoised estimate (B, *S) in D's units with its state mapped into the states' range (`clamp_output`)."""
        return self.to_diffusion(self.clamp_output(self.from_diffusion(y, x_cond)), x_cond)

    @abstractmethod
    def clamp_output(self, x: torch.Tensor) -> torch.Tensor:
        """D's output mapped into the states' range."""

    def denoise(self, x_sigma: torch.Tensor, sigma: torch.Tensor, x_cond: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
        """D(x_sigma; sigma) = c_skip x_sigma + c_out F(c_in x_sigma, ...), clamped, in D's units; sigma (B,), offset
        noise aside."""
        sigma = self.noise.total_sigma(sigma)  # (B,) what the preconditioning sees
        f_x = self.network(x_sigma, sigma, x_cond, actions)  # (B, *S)
        return self.clamped(self.precond.denoised(x_sigma, sigma.view(-1, 1, 1, 1), f_x), x_cond)

    def term(self, x_cond: torch.Tensor, actions: torch.Tensor, x_target: torch.Tensor, mask: torch.Tensor
             ) -> tuple[torch.Tensor, torch.Tensor]:
        """One loss term and D's one-step prediction (a state): MSE of F against (x0 - c_skip x_sigma) / c_out, with
        x0 the target in D's units, detached."""
        x0 = self.to_diffusion(x_target.detach(), x_cond.detach())  # (B, *S) stop-gradient target
        sigma = self.noise.sample_sigma(x0.shape[0], x0.device)  # (B,)
        x_sigma = self.noise.add_noise(x0, sigma)  # (B, *S), no gradient: built from x0
        sigma = self.noise.total_sigma(sigma)  # (B,) the offset noise included
        s = sigma.view(-1, 1, 1, 1)
        f_x = self.network(x_sigma, sigma, x_cond, actions)  # (B, *S)
        loss = masked_mse(f_x, self.precond.target(x0, x_sigma, s), mask.float())
        x_hat = self.clamped(self.precond.denoised(x_sigma, s, f_x), x_cond)  # (B, *S) in D's units
        return loss, self.from_diffusion(x_hat, x_cond)

    def sequence_loss(self, states: torch.Tensor, batch: dict[str, Any]) -> tuple[torch.Tensor, dict[str, float]]:
        """The k-term loss on states (B, n + k, *S) of a world-model batch."""
        n = self.num_conditioning
        actions, mask = batch["action"], batch["mask_obs"]  # (B, L) each
        terms = states.shape[1] - n
        if terms < 1:
            raise ValueError(f"world-model segments need more than {n} frames, got {states.shape[1]}")
        cond = list(states[:, :n].unbind(1))  # n x (B, *S)
        losses, switched = [], 0
        for i in range(terms):
            loss_i, x_hat = self.term(torch.stack(cond[-n:], 1), actions[:, i:i + n], states[:, n + i], mask[:, n + i])
            losses.append(loss_i)
            use_prediction = i + 1 < terms and random.random() < self.random_switch
            switched += use_prediction
            cond.append(x_hat.detach() if use_prediction else states[:, n + i])
        loss = torch.stack(losses).mean()
        logs = {"loss": loss.item(), "switched": float(switched)}
        logs |= {f"loss_term{i + 1}": term.item() for i, term in enumerate(losses)}
        return loss, logs

    def loss(self, batch: dict[str, Any]) -> tuple[torch.Tensor, dict[str, float]]:
        """The diffusion loss on a world-model batch of segments of n + k frames."""
        return self.sequence_loss(self.encode(batch["obs"], batch["mask_obs"]), batch)

    @torch.no_grad()
    def imagine_step(self, states: torch.Tensor, actions: torch.Tensor, generator: torch.Generator | None = None) -> torch.Tensor:
        """Sample the next state (B, *S) from states (B, n, *S) and actions (B, n) with the EDM sampler."""
        x = self.sampler.initial_noise((states.shape[0], *self.state_shape), states.device, generator)  # (B, *S)
        y = self.sampler.sample(lambda x_sigma, sigma: self.denoise(x_sigma, sigma, states, actions), x, generator)
        return self.from_diffusion(y, states)
