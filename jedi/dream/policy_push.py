"""What moves the policy in imagination: per action, the push its logit gets from the rewards, the values, the entropy.

The actor-critic's policy loss is −mean((G_t − V(s_t)) log π(a_t | s_t)) − η mean(H(π(·|s_t))) over the B×T imagined
steps of an update. Its descent direction on the logit of action b at one step is (G_t − V(s_t)) (1[a_t = b] − π_t(b))
plus η ∂H/∂logit_b = −η π_t(b) (log π_t(b) + H_t), and with a trust region (`anchor_weight` β) β (π_anchor,t(b) − π_t(b)).
The λ-return G_t splits into the part the imagined rewards make, G_t − G⁰_t (G⁰_t the same λ-return with every reward
set to 0), and the part the critic's bootstraps make, G⁰_t − V(s_t). `policy_push` averages each part's push over
`updates` rollouts of the run's own imagination (the world model and the actor-critic frozen, nothing stepped): where
the reward part favours an action the game does not reward (`jedi.dream.reward_by_action`), the policy climbs the
world model's error. The reward part splits further, exactly (λ-returns are linear in the rewards), by the imagined
step k = 1..horizon of its episode at which each reward came.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch

from jedi.agent.actor_critic import ActorCriticConfig, bootstrap_values, policy_mask
from jedi.agent.imagination import ImaginationStream, Imagined
from jedi.datamodules.replay import EpisodeReplay
from jedi.dream.contexts import sample_contexts
from jedi.models.actor_critic_loss import step_mean
from jedi.models.returns import lambda_returns

PARTS = ("reward", "value", "entropy_bonus", "anchor")


def replay_starts(replay: EpisodeReplay, rng: np.random.Generator, length: int):
    """Imagination starts from the replay: n real segments of `length` frames and the actions taken at them."""

    def starts(n: int) -> dict[str, Any]:
        c = sample_contexts(replay, rng, n, length, 1)
        action = torch.cat([c.action, c.real_action[:, :1]], dim=1)  # (n, length): the last one is the policy's slot
        return {"obs": c.obs, "action": action, "mask_obs": torch.ones(n, length, dtype=torch.bool)}

    return starts


def logit_push(advantage: torch.Tensor, actions: torch.Tensor, pi: torch.Tensor,
               mask: torch.Tensor | None = None) -> torch.Tensor:
    """mean over the policy's steps of advantage (B, T) x (1[a_t = b] - pi_t(b)): the policy term's descent direction
    per logit (A,)."""
    onehot = torch.nn.functional.one_hot(actions, pi.shape[-1]).to(pi)  # (B, T, A)
    return step_mean(advantage[..., None] * (onehot - pi), mask)


def entropy_push(log_pi: torch.Tensor, entropy_weight: float, mask: torch.Tensor | None = None) -> torch.Tensor:
    """mean over the policy's steps of entropy_weight x dH/dlogit_b = -entropy_weight pi_b (log pi_b + H), per logit
    (A,)."""
    pi = log_pi.exp()  # (B, T, A)
    entropy = -(pi * log_pi).sum(-1, keepdim=True)  # (B, T, 1)
    return step_mean(-entropy_weight * pi * (log_pi + entropy), mask)


def anchor_push(logits: torch.Tensor, anchor_logits: torch.Tensor | None, anchor_weight: float,
                mask: torch.Tensor | None = None) -> torch.Tensor:
    """mean over the policy's steps of the trust region's descent direction anchor_weight x (pi_anchor - pi) per
    logit (A,); zeros without an anchor."""
    if anchor_logits is None:
        return logits.new_zeros(logits.shape[-1])
    return step_mean(anchor_weight * (anchor_logits.softmax(-1) - logits.softmax(-1)), mask)


def returns_of(traj: Imagined, reward: torch.Tensor, cfg: ActorCriticConfig) -> torch.Tensor:
    """The λ-returns (B, T) of the rollout `traj` with its rewards replaced by `reward` (B, T)."""
    return lambda_returns(reward, traj.terminated, traj.truncated, bootstrap_values(traj, cfg), cfg.gamma, cfg.lam)


@torch.no_grad()
def policy_push(world_model: Any, actor_critic: Any, replay: EpisodeReplay, updates: int = 20, batch_size: int = 32,
                segment_length: int | None = None, seed: int = 0) -> dict[str, Any]:
    """Per action, over `updates` rollouts of a fresh imagination stream, on the steps the policy term trains on
    (`policy_steps`): the share of imagined steps that took it and the mean push on its logit from the rewards, the
    values and the entropy bonus; the reward push split by the imagined step (1..horizon) whose reward it is; with
    the mean policy entropy: {"actions", "steps", "taken": [..], "entropy", "reward": [..], "value": [..],
    "entropy_bonus": [..], "anchor": [..], "reward_by_step": [[..] per step]}."""
    if updates < 1 or batch_size < 1:
        raise ValueError(f"updates and batch_size must be >= 1, got {updates} and {batch_size}")
    cfg = actor_critic.config
    length = segment_length or world_model.dynamics.num_conditioning
    starts = replay_starts(replay, np.random.default_rng(seed), length)
    stream = ImaginationStream(batch_size, cfg.horizon, cfg.expected_reward)
    torch.manual_seed(seed)  # the policy's and R's samples
    num_actions = world_model.num_actions
    pushes = {part: torch.zeros(num_actions) for part in PARTS}
    by_step = torch.zeros(cfg.horizon, num_actions)  # (H, A) the reward push from rewards of imagined step k
    taken, entropy = torch.zeros(num_actions), 0.0
    for _ in range(updates):
        traj = stream.rollout(world_model, actor_critic.net, starts, cfg.backup_every or cfg.horizon, actor_critic.anchor)
        no_reward = returns_of(traj, torch.zeros_like(traj.reward), cfg)  # (B, T) G⁰: the bootstraps' part alone
        log_pi = traj.logits.float().log_softmax(-1)  # (B, T, A)
        pi = log_pi.exp()
        mask = policy_mask(traj, cfg)  # (B, T) the steps the policy term trains on, None: all
        pushes["reward"] += logit_push(returns_of(traj, traj.reward, cfg) - no_reward, traj.actions, pi, mask)
        pushes["value"] += logit_push(no_reward - traj.values, traj.actions, pi, mask)
        pushes["entropy_bonus"] += entropy_push(log_pi, actor_critic.current_entropy_weight(), mask)
        pushes["anchor"] += anchor_push(traj.logits.float(), traj.anchor_logits, cfg.anchor_weight, mask)
        for k in range(cfg.horizon):
            only_k = returns_of(traj, traj.reward * (traj.step == k + 1), cfg)  # (B, T) step k's rewards alone
            by_step[k] += logit_push(only_k - no_reward, traj.actions, pi, mask)
        trained = traj.actions if mask is None else traj.actions[mask]
        taken += torch.bincount(trained.flatten(), minlength=num_actions).float()
        entropy += float(step_mean(-(pi * log_pi).sum(-1, keepdim=True), mask))
    return {"actions": num_actions, "steps": int(taken.sum()), "taken": (taken / taken.sum()).tolist(),
            "entropy": entropy / updates, **{part: (push / updates).tolist() for part, push in pushes.items()},
            "reward_by_step": (by_step / updates).tolist()}
