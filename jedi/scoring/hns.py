"""The human-normalized score (HNS) of a raw game score."""

from __future__ import annotations

import numpy as np

from jedi.games import canonical_game, games


def hns(game: str, score: float | np.ndarray) -> float | np.ndarray:
    """Human-normalized score: (score - random) / (human - random)."""
    g = games()[canonical_game(game)]
    normalized = (np.asarray(score, dtype=float) - g.random) / (g.human - g.random)
    return float(normalized) if normalized.ndim == 0 else normalized
