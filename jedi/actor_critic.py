"""The `ActorCritic` LightningModule: the policy/value network trained in imagination with λ-returns (DESIGN.md §4)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import lightning as L
import torch

from jedi.imagination import imagine
from jedi.models.actor_critic import ActorCriticNet
from jedi.models.actor_critic_loss import actor_critic_loss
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
    horizon: int = 15
    gamma: float = 0.985
    lam: float = 0.95
    entropy_weight: float = 1e-3
    value_weight: float = 1.0
    optim: OptimConfig = field(default_factory=actor_critic_optim_default)


class ActorCritic(L.LightningModule):
    """pi and V on the world model's states; `loss(batch, world_model)` imagines from the batch and returns (loss, logs)."""

    def __init__(self, num_actions: int, in_features: int, config: ActorCriticConfig | None = None) -> None:
        super().__init__()
        self.config = config or ActorCriticConfig()
        self.net = ActorCriticNet(num_actions, in_features, self.config.lstm_dim)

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
