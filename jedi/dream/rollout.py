"""The dream: the world model rolled H steps from real contexts, under the agent's policy, the real actions or given ones."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import torch

from jedi.dream.contexts import Contexts
from jedi.models.actor_critic_net import ActorCriticNet

ActionSource = str | Sequence[int]  # "policy", "real" (the replay's, then the policy's), or one action per step


@dataclass
class Dream:
    """H imagined steps from K contexts."""

    z: torch.Tensor  # (K, H, *S) imagined states
    real_z: torch.Tensor  # (K, H, *S) the encoded real continuation (zeros past its end)
    context_z: torch.Tensor  # (K, n, *S) the encoded context
    action: torch.Tensor  # (K, H) the action before each imagined state
    reward_p: torch.Tensor  # (K, H, 3) R's probabilities of the reward signs -1, 0, +1
    end: torch.Tensor  # (K, H) R's termination probability

    @property
    def reward(self) -> torch.Tensor:
        """(K, H) R's expected reward sign, p(+1) - p(-1)."""
        return self.reward_p[..., 2] - self.reward_p[..., 0]


def step_actions(source: ActionSource, t: int, policy: torch.Tensor, contexts: Contexts) -> torch.Tensor:
    """The actions (K,) of step t: the policy's sample, the real ones while the episode lasts, or the given one."""
    if isinstance(source, str):
        if source == "policy":
            return policy
        if source == "real":
            return torch.where(t < contexts.real_length, contexts.real_action[:, t], policy)
        raise ValueError(f"actions: 'policy', 'real' or a list of actions, got {source!r}")
    return torch.full_like(policy, int(source[t % len(source)]))


@torch.no_grad()
def dream(world_model: Any, net: ActorCriticNet, contexts: Contexts, horizon: int, actions: ActionSource = "policy",
          generator: torch.Generator | None = None) -> Dream:
    """Roll the world model `horizon` steps from each context (the policy's and R's recurrent states burnt in on it)."""
    dynamics, reward_end = world_model.dynamics, world_model.reward_end
    n = dynamics.num_conditioning
    context_z = world_model.encode(contexts.obs)  # (K, n, *S)
    k = context_z.shape[0]
    _, _, r_state = reward_end(context_z[:, :-1], contexts.action, context_z[:, 1:] if reward_end.pair else None)
    hx = net.initial_state(k, context_z.device)
    for t in range(n - 1):
        _, _, hx = net(context_z[:, t], hx)
    states, history = context_z, contexts.action  # (K, n, *S), (K, n - 1)
    out: dict[str, list[torch.Tensor]] = {"z": [], "action": [], "reward_p": [], "end": []}
    for t in range(horizon):
        z_t = states[:, -1]  # (K, *S)
        logits, _, hx = net(z_t, hx)  # (K, A)
        sampled = torch.multinomial(logits.softmax(-1), 1, generator=generator)[:, 0]  # (K,)
        a_t = step_actions(actions, t, sampled, contexts)  # (K,)
        acts = torch.cat([history, a_t[:, None]], dim=1)[:, -n:]  # (K, n)
        z_next, reward_logits, end_logits, r_state = world_model.step(states, acts, r_state, generator)  # (K, *S)
        out["z"].append(z_next)
        out["action"].append(a_t)
        out["reward_p"].append(reward_logits.softmax(-1))  # (K, 3)
        out["end"].append(end_logits.softmax(-1)[:, 1])
        states = torch.cat([states, z_next[:, None]], dim=1)[:, -n:]  # (K, n, *S)
        history = acts[:, 1:]  # (K, n - 1)
    real_z = world_model.encode(contexts.real_obs, contexts.valid)  # (K, H, *S)
    return Dream(real_z=real_z, context_z=context_z, **{key: torch.stack(v, dim=1) for key, v in out.items()})
