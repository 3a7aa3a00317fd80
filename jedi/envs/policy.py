"""The policy interface that environment collection and evaluation call, and a random policy."""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np


@runtime_checkable
class Policy(Protocol):
    """Acts on a batch of environments; recurrent policies keep one state per environment."""

    def act(self, obs: np.ndarray, first: np.ndarray) -> np.ndarray:
        """Actions (n_envs,) int64 for observations (n_envs, H, W, 3) uint8.

        `first[i]` is True when obs[i] is the first observation of a new episode (reset that env's state).
        """
        ...


class RandomPolicy:
    """Uniformly random actions, seeded (DIAMOND's first-epoch collection; tests)."""

    def __init__(self, num_actions: int, seed: int | None = None) -> None:
        self.num_actions = num_actions
        self.rng = np.random.default_rng(seed)

    def act(self, obs: np.ndarray, first: np.ndarray) -> np.ndarray:
        """One uniformly random action per environment."""
        return self.rng.integers(0, self.num_actions, size=len(obs), dtype=np.int64)  # (n_envs,)
