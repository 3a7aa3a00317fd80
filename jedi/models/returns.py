"""λ-returns over an imagined (or real) trajectory, with terminations and truncations (DIAMOND's definition)."""

from __future__ import annotations

import torch


def lambda_returns(
    reward: torch.Tensor,
    terminated: torch.Tensor,
    truncated: torch.Tensor,
    next_value: torch.Tensor,
    gamma: float = 0.985,
    lam: float = 0.95,
) -> torch.Tensor:
    """G_t = r_t + γ (1 - d_t) [(1 - λ) V(s_{t+1}) + λ G_{t+1}], with G = r + γ V(s_{t+1}) where truncated or at the end.

    All inputs are (B, H): reward r_t (already in {-1, 0, 1} in imagination), terminated d_t and truncated as
    0/1 or bool, next_value V(s_{t+1}). A termination stops bootstrapping; a truncation bootstraps fully from
    V(s_{t+1}) and does not look past it.
    """
    if not (reward.shape == terminated.shape == truncated.shape == next_value.shape) or reward.dim() != 2:
        raise ValueError("reward, terminated, truncated and next_value must all be (B, H)")
    not_end = 1 - terminated.float()  # (B, H)
    cut = (terminated.bool() | truncated.bool()).float()  # (B, H): G_{t+1} is not used
    returns = torch.empty_like(reward)  # (B, H)
    g_next = next_value[:, -1]  # (B,) the horizon's last step bootstraps fully
    for t in reversed(range(reward.shape[1])):
        last = float(t == reward.shape[1] - 1)
        keep = (1 - cut[:, t]) * (1 - last)  # weight on G_{t+1}: 0 past a cut or at the horizon's end
        mix = keep * ((1 - lam) * next_value[:, t] + lam * g_next) + (1 - keep) * next_value[:, t]
        returns[:, t] = reward[:, t] + gamma * not_end[:, t] * mix
        g_next = returns[:, t]
    return returns
