"""The dynamics plugin interface: what the world model, imagination and the actor-critic ask of a dynamics model."""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import Any

import torch
from torch import nn


class Dynamics(nn.Module, ABC):
    """A dynamics model over states: JEDI's latents, or pixels for DIAMOND; selected in YAML with `class_path`.

    States are what the reward/end model and the actor-critic read: `encode` maps frames to states (with
    gradient where the encoder learns from the other losses), `loss` trains the model on a world-model batch,
    `imagine_step` samples the next state from the last `num_conditioning` states and actions.
    """

    method: str = "model"  # name written to scores.json
    num_conditioning: int = 4
    state_shape: tuple[int, ...]  # (C, H, W) of one state

    @abstractmethod
    def encode(self, obs: torch.Tensor, mask: torch.Tensor | None = None) -> torch.Tensor:
        """uint8 frames (B, L, 3, H, W) -> states (B, L, *state_shape); padding (mask (B, L) false) is mid-gray."""

    @abstractmethod
    def loss(self, batch: dict[str, Any]) -> tuple[torch.Tensor, dict[str, float]]:
        """(loss, logs) on a world-model batch of segments (obs (B, L, 3, H, W), action (B, L), masks)."""

    @abstractmethod
    def imagine_step(self, states: torch.Tensor, actions: torch.Tensor, generator: torch.Generator | None = None) -> torch.Tensor:
        """The next state (B, *state_shape) after states (B, n, *state_shape) and their actions (B, n)."""

    def encoder_parameters(self) -> list[nn.Parameter]:
        """Parameters of the frame encoder, trained at `encoder_lr_scale` by every loss that reaches it (none by default)."""
        return []

    def model_parameters(self) -> list[nn.Parameter]:
        """Every parameter that is not the encoder's."""
        encoder = {id(p) for p in self.encoder_parameters()}
        return [p for p in self.parameters() if id(p) not in encoder]

    @property
    def encoder_lr_scale(self) -> float:
        """Learning-rate factor of the encoder relative to the optimizer it is part of."""
        return 1.0
