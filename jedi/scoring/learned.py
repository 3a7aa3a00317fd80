"""The learning rule of the CPU Atari setting (docs/atari_cpu.md): whether a run clearly learned its game.

A game is *clearly learned* by a run when at least `MIN_EPISODES` of its 100 final test episodes reach the
game's threshold: near-random policies reach these thresholds in under 5% of episodes (tools/analysis/reference_policies.py
measures the random policy and the best constant action of each game).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from jedi.games import canonical_game
from jedi.scoring.bootstrap import percentile_ci

THRESHOLDS = {"RoadRunner": 500.0, "KungFuMaster": 1200.0, "Boxing": 12.0}  # the development games
MIN_EPISODES = 15  # of 100 final test episodes


def episodes_at_threshold(game: str, returns: Sequence[float]) -> int:
    """How many episodes' returns reach the game's threshold."""
    return int(np.sum(np.asarray(returns, dtype=float) >= THRESHOLDS[canonical_game(game)]))


def clearly_learned(game: str, returns: Sequence[float]) -> bool:
    """Whether at least MIN_EPISODES of the episodes reach the game's threshold."""
    return episodes_at_threshold(game, returns) >= MIN_EPISODES


def mean_ci(returns: Sequence[float], reps: int = 2000, seed: int = 0) -> list[float]:
    """The 95% percentile-bootstrap interval of the mean return over episodes."""
    x = np.asarray(returns, dtype=float)  # (n,)
    idx = np.random.default_rng(seed).integers(0, len(x), size=(reps, len(x)))  # (reps, n)
    return percentile_ci(x[idx].mean(axis=1))
