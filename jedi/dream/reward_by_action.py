"""Where the imagined reward's dependence on the action comes from: R's action input or D's drawing of the outcome.

For K contexts of a replay (`num_conditioning` real frames, then the real step from the last one) and for every
action a, R's mean probabilities of a positive and of a negative reward for that step, read four ways
(`WorldModel.read_step`, calibrated as imagination samples it):

- `imagined`: D's outcome of a, R given a: what the actor-critic's imagination rewards a with;
- `outcome_only`: D's outcome of a, R given the real action: what a changes through D alone;
- `action_only`: D's outcome of the real action, R given a: what a changes through R's action input alone;
- `real_outcome`: the encoded real next frame, R given a.

Beside them, `data`: the replay's rates of positive and negative rewards of the steps that took a. Where `imagined`
follows `action_only` and `outcome_only` is flat, the policy climbs R's reading of the action, not a consequence D
draws; where `imagined` ranks an action far above its `data` rate, the policy can climb what the game does not give.
`agreement` is the rank correlation (Spearman's) across the actions the replay took between each reading's positive
probability and the replay's positive rate.
Only the pair R (`model.reward_end.pair`) reads the outcome; for R reading z_t alone `outcome_only` is flat by design.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import torch

from jedi.datamodules.replay import EpisodeReplay
from jedi.dream.contexts import sample_contexts

READINGS = ("imagined", "outcome_only", "action_only", "real_outcome")


def data_rates(replay: EpisodeReplay, num_actions: int) -> dict[str, list[float | None]]:
    """Per action: the replay's steps that took it and the rates of positive and negative rewards among them."""
    episodes = [replay.episode(k) for k in range(len(replay.lengths))]
    actions = np.concatenate([e["action"] for e in episodes]).astype(np.int64)  # (N,)
    rewards = np.concatenate([e["reward"] for e in episodes])  # (N,)
    out: dict[str, list] = {"steps": [], "positive": [], "negative": []}
    for a in range(num_actions):
        took = actions == a
        out["steps"].append(int(took.sum()))
        out["positive"].append(float((rewards[took] > 0).mean()) if took.any() else None)
        out["negative"].append(float((rewards[took] < 0).mean()) if took.any() else None)
    return out


def average_ranks(x: np.ndarray) -> np.ndarray:
    """1-based ranks of x, tied values sharing their mean rank."""
    _, inverse, counts = np.unique(x, return_inverse=True, return_counts=True)
    last = np.cumsum(counts)  # the rank of each distinct value's last copy
    return (last - (counts - 1) / 2)[inverse]


def spearman(x: Sequence[float], y: Sequence[float]) -> float | None:
    """Spearman's rank correlation of x and y (ties at their mean rank); None for fewer than 3 values or a constant."""
    if len(x) < 3:
        return None
    rx, ry = average_ranks(np.asarray(x, float)), average_ranks(np.asarray(y, float))
    dx, dy = rx - rx.mean(), ry - ry.mean()
    norm = np.sqrt((dx ** 2).sum() * (dy ** 2).sum())
    return float((dx * dy).sum() / norm) if norm > 0 else None


def sign_probabilities(world_model: Any, z_t: torch.Tensor, a_t: torch.Tensor, z_next: torch.Tensor,
                       r_state: Any) -> tuple[float, float]:
    """R's mean probabilities of a positive and of a negative reward for the steps z_t (K, *S), a_t (K,) -> z_next."""
    reward_logits, _, _ = world_model.read_step(z_t, a_t, z_next, r_state)  # (K, 3)
    p = reward_logits.float().softmax(-1)  # (K, 3): the signs -1, 0, +1
    return float(p[:, 2].mean()), float(p[:, 0].mean())


@torch.no_grad()
def reward_by_action(world_model: Any, replay: EpisodeReplay, contexts: int = 400, seed: int = 0) -> dict[str, Any]:
    """Per action, R's positive and negative reward probabilities read the four ways of the module docstring, and
    the replay's rates: {"actions", "contexts", "data": {...}, "<reading>": {"positive": [..], "negative": [..]},
    "agreement": {"<reading>": Spearman's rho}}."""
    if contexts < 1:
        raise ValueError(f"contexts must be >= 1, got {contexts}")
    n, num_actions = world_model.dynamics.num_conditioning, world_model.num_actions
    generator = torch.Generator().manual_seed(seed)
    c = sample_contexts(replay, np.random.default_rng(seed), contexts, n, 1)
    c = type(c)(**{k: v[c.real_length > 0] for k, v in vars(c).items()})  # contexts with a real next step
    if not len(c.real_length):
        raise ValueError("no context of the replay has a real next step")
    z = world_model.encode(c.obs)  # (K, n, *S)
    z_t, real_next = z[:, -1], world_model.encode(c.real_obs)[:, 0]  # (K, *S), (K, *S)
    pair = world_model.reward_end.pair
    _, _, r_state = world_model.reward_end(z[:, :-1], c.action, z[:, 1:] if pair else None)
    a_real = c.real_action[:, 0]  # (K,)

    def outcome(a: torch.Tensor) -> torch.Tensor:
        """D's one-step outcome (K, *S) of the last context state under a (K,)."""
        return world_model.dynamics.imagine_step(z, torch.cat([c.action, a[:, None]], 1), generator)  # (K, *S)

    of_real = outcome(a_real)  # (K, *S)
    out: dict[str, Any] = {"actions": num_actions, "contexts": len(a_real), "data": data_rates(replay, num_actions)}
    for reading in READINGS:
        out[reading] = {"positive": [], "negative": []}
    for a in range(num_actions):
        a_all = torch.full_like(a_real, a)  # (K,)
        of_a = outcome(a_all)  # (K, *S)
        given = {"imagined": (a_all, of_a), "outcome_only": (a_real, of_a), "action_only": (a_all, of_real),
                 "real_outcome": (a_all, real_next)}
        for reading, (action, nxt) in given.items():
            positive, negative = sign_probabilities(world_model, z_t, action, nxt, r_state)
            out[reading]["positive"].append(positive)
            out[reading]["negative"].append(negative)
    took = [a for a in range(num_actions) if out["data"]["steps"][a]]
    out["agreement"] = {reading: spearman([out[reading]["positive"][a] for a in took],
                                          [out["data"]["positive"][a] for a in took]) for reading in READINGS}
    return out
