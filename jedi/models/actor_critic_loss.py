"""The actor-critic loss in imagination: REINFORCE with a value baseline, entropy bonus, value regression (DIAMOND)."""

from __future__ import annotations

import torch
from torch.distributions import Categorical


def masked_mean(x: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    """Mean of x over the positions where mask is true."""
    mask = mask.float()
    return (x * mask).sum() / mask.sum().clamp(min=1)


def actor_critic_loss(
    logits: torch.Tensor,
    actions: torch.Tensor,
    values: torch.Tensor,
    returns: torch.Tensor,
    mask: torch.Tensor,
    entropy_weight: float = 1e-3,
    value_weight: float = 1.0,
) -> tuple[torch.Tensor, dict[str, float]]:
    """(loss, logs) for logits (B, H, A), actions (B, H), values V(s_t) (B, H), λ-returns (B, H), mask (B, H).

    The advantage G_t - V(s_t) is detached (no gradient into the critic through the policy term) and the
    returns are targets only (no gradient through the imagined rollout).
    """
    returns = returns.detach()
    dist = Categorical(logits=logits)
    advantage = (returns - values).detach()  # (B, H)
    policy = -masked_mean(dist.log_prob(actions) * advantage, mask)
    entropy = masked_mean(dist.entropy(), mask)
    value = masked_mean((values - returns) ** 2, mask)
    loss = policy - entropy_weight * entropy + value_weight * value
    logs = {"loss_policy": policy.item(), "entropy": entropy.item(), "loss_value": value.item(), "loss": loss.item()}
    return loss, logs
