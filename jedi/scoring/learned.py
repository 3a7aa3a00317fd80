"""The learning rule (docs/atari_cpu.md): whether a run clearly beat both the random policy and the best constant action.

A run has *learned* its game when, against each reference policy (the uniformly random policy and the best constant
action, measured on the final evaluation's test seeds by tools/analysis/reference_policies.py), the 2.5% quantile of
the bootstrap distribution of mean(run) - mean(reference) exceeds 0.01 x (human - random) of the game's published
scores: 10,000 resamples, the two samples resampled independently. No number in the rule is a game's own.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from jedi.games import canonical_game, games
from jedi.scoring.bootstrap import percentile_ci

RESAMPLES = 10_000
QUANTILE = 0.025
MARGIN = 0.01  # of (human - random), the game's published scores
REFERENCES = ("random", "best_constant")


def margin(game: str) -> float:
    """The rule's margin on a game: 0.01 x (human - random) of its published scores."""
    g = games()[canonical_game(game)]
    return MARGIN * (g.human - g.random)


def difference_means(run: Sequence[float], reference: Sequence[float], resamples: int = RESAMPLES,
                     seed: int = 0) -> np.ndarray:
    """The bootstrap distribution (resamples,) of mean(run) - mean(reference), each sample resampled on its own."""
    x, y = np.asarray(run, dtype=float), np.asarray(reference, dtype=float)  # (n,), (m,)
    if x.size == 0 or y.size == 0:
        raise ValueError("the rule needs at least one episode of the run and of the reference")
    rng = np.random.default_rng(seed)
    run_means = x[rng.integers(0, x.size, size=(resamples, x.size))].mean(axis=1)  # (resamples,)
    reference_means = y[rng.integers(0, y.size, size=(resamples, y.size))].mean(axis=1)  # (resamples,)
    return run_means - reference_means


def difference_lower_bound(run: Sequence[float], reference: Sequence[float], resamples: int = RESAMPLES,
                           quantile: float = QUANTILE, seed: int = 0) -> float:
    """The `quantile` of the bootstrap distribution of mean(run) - mean(reference), each sample resampled on its own."""
    return float(np.quantile(difference_means(run, reference, resamples, seed), quantile))


def difference_interval(run: Sequence[float], other: Sequence[float], resamples: int = RESAMPLES,
                        seed: int = 0) -> list[float]:
    """The 95% interval (2.5% and 97.5% quantiles) of the bootstrap distribution of mean(run) - mean(other)."""
    return [float(q) for q in np.quantile(difference_means(run, other, resamples, seed), [QUANTILE, 1 - QUANTILE])]


def learned(game: str, returns: Sequence[float], references: Mapping[str, Sequence[float]]) -> dict[str, Any]:
    """The rule on one run: the margin, the lower bound against each of `REFERENCES` (their episodes' returns) and
    the verdict, true when every lower bound exceeds the margin."""
    missing = [name for name in REFERENCES if name not in references]
    if missing:
        raise KeyError(f"the rule needs the {' and the '.join(missing)} reference of {game}")
    m = margin(game)
    bounds = {name: difference_lower_bound(returns, references[name]) for name in REFERENCES}
    return {"margin": m, "lower_bounds": bounds, "learned": all(b > m for b in bounds.values())}


def mean_ci(returns: Sequence[float], reps: int = 2000, seed: int = 0) -> list[float]:
    """The 95% percentile-bootstrap interval of the mean return over episodes."""
    x = np.asarray(returns, dtype=float)  # (n,)
    idx = np.random.default_rng(seed).integers(0, len(x), size=(reps, len(x)))  # (reps, n)
    return percentile_ci(x[idx].mean(axis=1))
