"""The `ActorCritic` LightningModule: the policy/value network trained in imagination with λ-returns (DESIGN.md §4)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import lightning as L
import torch
from torch import nn

from jedi.imagination import imagine
from jedi.models.actor_critic import ActorCriticNet
from jedi.models.actor_critic_loss import actor_critic_loss
from jedi.models.encoder import Encoder
from jedi.models.returns import lambda_returns
from jedi.optim import Optim, OptimConfig, component_optimizer
from jedi.world_model import WorldModel


def actor_critic_optim_default() -> OptimConfig:
    """The actor-critic's optimizer: no weight decay, warm-up 100, clip 100."""
    return OptimConfig(weight_decay=0.0, warmup_steps=100, max_grad_norm=100.0)


@dataclass
class ActorCriticConfig:
    """Network size, imagination and loss settings of the actor-critic (DESIGN.md §4)."""

    lstm_dim: int = 512
    encoder_channels: tuple[int, ...] | None = None  # DIAMOND's own CNN, e.g. [32, 32, 64, 64]; None: flattened state
    encoder_downsample: tuple[bool, ...] | None = None  # a 2x max-pool after each level where true
    horizon: int = 15
    gamma: float = 0.985
    lam: float = 0.95
    entropy_weight: float = 1e-3
    value_weight: float = 1.0
    optim: OptimConfig = field(default_factory=actor_critic_optim_default)


def state_encoder(state_shape: tuple[int, ...], config: ActorCriticConfig) -> tuple[nn.Module | None, int]:
    """The actor-critic's own encoder of states (C, H, W) and its output size; (None, C H W) without one (JEDI)."""
    if config.encoder_channels is None:
        return None, math.prod(state_shape)
    channels = tuple(config.encoder_channels)
    downsample = tuple(config.encoder_downsample or (True,) * len(channels))
    c, h, w = state_shape
    shrink = 2 ** sum(bool(d) for d in downsample)
    encoder = nn.Sequential(Encoder(c, channels, downsample, clamp=None), nn.Flatten())
    return encoder, channels[-1] * (h // shrink) * (w // shrink)


class ActorCritic(L.LightningModule):
    """pi and V on the world model's states; `loss(batch, world_model)` imagines from the batch and returns (loss, logs)."""

    def __init__(self, num_actions: int, state_shape: tuple[int, ...], config: ActorCriticConfig | None = None) -> None:
        super().__init__()
        self.config = config or ActorCriticConfig()
        encoder, in_features = state_encoder(state_shape, self.config)
        self.net = ActorCriticNet(num_actions, in_features, self.config.lstm_dim, encoder)

    def loss(self, batch: dict[str, Any], world_model: WorldModel) -> tuple[torch.Tensor, dict[str, float]]:
        """Imagine H steps from the batch's burn-in segments (world model frozen), then REINFORCE + value loss."""
        cfg = self.config
        traj = imagine(world_model, self.net, batch, cfg.horizon)
        no_truncation = torch.zeros_like(traj.reward)  # (B, H)
        returns = lambda_returns(traj.reward, traj.terminated, no_truncation, traj.values[:, 1:].detach(), cfg.gamma, cfg.lam)
        loss, logs = actor_critic_loss(traj.logits, traj.actions, traj.values[:, :-1], returns, traj.mask,
                                       cfg.entropy_weight, cfg.value_weight)
        logs["imagined_return"] = (traj.reward * traj.mask).sum(1).mean().item()
        logs["imagined_lambda_return"] = returns[:, 0].mean().item()
        logs["imagined_termination"] = traj.terminated.max(1).values.mean().item()
        return loss, logs

    def make_optimizer(self) -> Optim:
        """AdamW (no weight decay) with warm-up, over the network's parameters."""
        return component_optimizer(self, self.net.parameters(), self.config.optim)
