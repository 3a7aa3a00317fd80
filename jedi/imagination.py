"""Imagination: burn-in on real frames, then H steps of policy, dynamics sampling and sampled rewards/ends, batched."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import torch
from torch.distributions import Categorical

from jedi.models.actor_critic import ActorCriticNet
from jedi.world_model import WorldModel


@dataclass
class Imagined:
    """An imagined batch of trajectories of H steps from B real starting points."""

    logits: torch.Tensor  # (B, H, A) policy logits, with gradient
    actions: torch.Tensor  # (B, H) sampled actions
    values: torch.Tensor  # (B, H + 1) V(s_0..s_H), with gradient
    reward: torch.Tensor  # (B, H) sampled rewards in {-1, 0, 1}
    terminated: torch.Tensor  # (B, H) sampled terminations, 0/1
    mask: torch.Tensor  # (B, H) steps not past an earlier termination


def imagine(world_model: WorldModel, actor_critic: ActorCriticNet, batch: dict[str, Any], horizon: int) -> Imagined:
    """Roll out the policy `horizon` steps in the frozen world model from each segment's last real frame.

    The first L - 1 frames of each segment (burn-in) warm up the actor-critic's and R's LSTMs; D conditions on
    the last `num_conditioning` states and actions, the newest action being the policy's. A segment whose last
    frame is an episode's final observation (no step was taken from it) is masked out entirely.
    """
    dynamics, reward_end = world_model.dynamics, world_model.reward_end
    with torch.no_grad():
        z = world_model.encode(batch["obs"])  # (B, L, *S)
    actions = batch["action"]  # (B, L)
    b, length = actions.shape
    n = dynamics.num_conditioning
    if length < n:
        raise ValueError(f"actor-critic segments need at least {n} frames (num_conditioning), got {length}")
    hx = actor_critic.initial_state(b, z.device)
    r_state = None
    with torch.no_grad():
        for t in range(length - 1):
            _, _, hx = actor_critic(z[:, t], hx)
        if length > 1:
            nxt = z[:, 1:] if reward_end.pair else None
            _, _, r_state = reward_end(z[:, :-1], actions[:, :-1], nxt)
    z_hist, a_hist = z[:, -n:], actions[:, -n:].clone()  # (B, n, *S), (B, n)
    z_t = z[:, -1]  # (B, *S)
    out: dict[str, list[torch.Tensor]] = {k: [] for k in ("logits", "actions", "values", "reward", "terminated")}
    for _ in range(horizon):
        logits, value, hx = actor_critic(z_t, hx)  # (B, A), (B,)
        a_t = Categorical(logits=logits.detach()).sample()  # (B,)
        a_hist = torch.cat([a_hist[:, :-1], a_t[:, None]], dim=1)  # (B, n) the action at z_t is the policy's
        with torch.no_grad():
            z_next = dynamics.imagine_step(z_hist, a_hist)  # (B, *S)
            nxt = z_next[:, None] if reward_end.pair else None
            rew_logits, end_logits, r_state = reward_end(z_t[:, None], a_t[:, None], nxt, r_state)  # (B, 1, 3), (B, 1, 2)
            reward = Categorical(logits=rew_logits[:, 0]).sample().float() - 1  # (B,)
            end = Categorical(logits=end_logits[:, 0]).sample().float()  # (B,)
        for key, value_t in zip(out, (logits, a_t, value, reward, end), strict=True):
            out[key].append(value_t)
        z_hist = torch.cat([z_hist[:, 1:], z_next[:, None]], dim=1)  # (B, n, *S)
        a_hist = torch.cat([a_hist[:, 1:], torch.zeros_like(a_t)[:, None]], dim=1)  # (B, n), last slot set next step
        z_t = z_next
    _, last_value, _ = actor_critic(z_t, hx)  # (B,)
    out["values"].append(last_value)
    traj = {k: torch.stack(v, dim=1) for k, v in out.items()}
    alive = torch.cumprod(1 - traj["terminated"], dim=1)  # (B, H) 0 from the first termination on
    mask = torch.cat([torch.ones_like(alive[:, :1]), alive[:, :-1]], dim=1).bool()  # (B, H) that step itself counts
    mask &= batch["mask_step"][:, -1:]  # a segment ending on an episode's final frame starts no rollout
    return Imagined(mask=mask, **traj)
