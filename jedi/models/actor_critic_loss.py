"""The actor-critic loss in imagination: REINFORCE with a value baseline, entropy bonus, value regression (DIAMOND);
optionally a trust region, the KL divergence from an anchor policy."""

from __future__ import annotations

import torch
from torch.distributions import Categorical


def step_mean(x: torch.Tensor, mask: torch.Tensor | None = None) -> torch.Tensor:
    """The mean of x (B, T, ...) over the imagined steps where mask (B, T) is true (every step if None; 0 where
    none is): (...)."""
    weight = x.new_ones(x.shape[:2]) if mask is None else mask.to(x)  # (B, T)
    count = weight.sum().clamp(min=1.0)
    return (x * weight.reshape(*weight.shape, *(1,) * (x.dim() - 2))).sum((0, 1)) / count


def actor_critic_loss(
    logits: torch.Tensor,
    actions: torch.Tensor,
    values: torch.Tensor,
    returns: torch.Tensor,
    entropy_weight: float = 1e-3,
    value_weight: float = 1.0,
    policy_mask: torch.Tensor | None = None,
    anchor_logits: torch.Tensor | None = None,
    anchor_weight: float = 0.0,
) -> tuple[torch.Tensor, dict[str, float]]:
    """(loss, logs) for logits (B, T, A), actions (B, T), values V(s_t) (B, T) and λ-returns (B, T), means over B x T;
    the policy and entropy terms' means over the steps where `policy_mask` (B, T) is true, if given (0 where none is).
    With `anchor_logits` (B, T, A), the loss adds anchor_weight x KL(pi_anchor || pi) over the same steps: its
    gradient on the logits is anchor_weight x (pi - pi_anchor), a pull of the policy towards the anchor's.

    The advantage G_t - V(s_t) is detached (no gradient into the critic through the policy term) and the
    returns are targets only (no gradient through the imagined rollout).
    """
    returns = returns.detach()
    dist = Categorical(logits=logits)
    entropy = step_mean(dist.entropy(), policy_mask)
    policy = step_mean(-dist.log_prob(actions) * (returns - values).detach(), policy_mask)
    value = value_weight * torch.nn.functional.mse_loss(values, returns)
    loss = policy - entropy_weight * entropy + value
    logs = {"loss_policy": policy.item(), "entropy": entropy.item(), "loss_value": value.item()}
    if anchor_logits is not None:
        log_anchor = anchor_logits.detach().float().log_softmax(-1)  # (B, T, A)
        kl = step_mean((log_anchor.exp() * (log_anchor - logits.float().log_softmax(-1))).sum(-1), policy_mask)
        loss = loss + anchor_weight * kl
        logs["anchor_kl"] = kl.item()
    logs["loss"] = loss.item()
    return loss, logs
