"""Performance profiles: the fraction of runs whose HNS exceeds tau, with bootstrap bands."""

from __future__ import annotations

import numpy as np

from jedi.scoring.bootstrap import DEFAULT_CONFIDENCE, DEFAULT_REPS, method_rng, percentile_ci, stratified_resample
from jedi.scoring.scores import MethodScores

FULL_TAUS = np.linspace(0.0, 8.0, 161)
TRUNCATED_TAUS = np.linspace(0.0, 0.4, 81)


def fraction_above(runs: np.ndarray, taus: np.ndarray) -> np.ndarray:
    """Fraction of each row's runs with HNS > tau; runs: (batch, n) -> (batch, n_taus)."""
    return np.stack([(runs > tau).mean(axis=-1) for tau in taus], axis=-1)


def performance_profile(
    scores: MethodScores,
    taus: np.ndarray,
    games: list[str] | None = None,
    *,
    reps: int = DEFAULT_REPS,
    seed: int = 0,
    confidence: float = DEFAULT_CONFIDENCE,
) -> tuple[np.ndarray, np.ndarray | None]:
    """Run-score distribution at each tau, (n_taus,), and its CI band, (n_taus, 2) (None without runs)."""
    games = list(scores.game_means) if games is None else games
    if not scores.has_runs:
        means = np.array([[scores.game_means[g] for g in games]])  # (1, n_games)
        return fraction_above(means, taus)[0], None
    runs, counts = scores.flat_runs(games)
    resampled = stratified_resample(runs, counts, reps, method_rng(seed, scores.name, "profile"))  # (reps, n)
    band = np.array(percentile_ci(fraction_above(resampled, taus), confidence))  # (n_taus, 2)
    return fraction_above(runs[None], taus)[0], band
