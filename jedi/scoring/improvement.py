"""Probability of improvement P(X > Y) between two methods (rliable's definition) with a bootstrap CI."""

from __future__ import annotations

import numpy as np

from jedi.scoring.bootstrap import DEFAULT_CONFIDENCE, DEFAULT_REPS, method_rng, percentile_ci, stratified_resample
from jedi.scoring.scores import MethodScores


def _pairwise(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """P(X > Y) + P(X = Y) / 2 over all run pairs of one game; x: (batch, n), y: (batch, m) -> (batch,)."""
    diff = x[:, :, None] - y[:, None, :]  # (batch, n, m)
    return (diff > 0).mean(axis=(1, 2)) + 0.5 * (diff == 0).mean(axis=(1, 2))


def probability_of_improvement(
    x: MethodScores,
    y: MethodScores,
    *,
    reps: int = DEFAULT_REPS,
    seed: int = 0,
    confidence: float = DEFAULT_CONFIDENCE,
) -> tuple[float, list[float]]:
    """Mean over the common games of P(X_g > Y_g); runs of both methods resampled independently."""
    if not (x.has_runs and y.has_runs):
        raise ValueError("probability of improvement needs run-level scores for both methods")
    games = [g for g in x.runs if g in y.runs]
    if not games:
        raise ValueError(f"{x.name} and {y.name} have no game in common")
    rng = method_rng(seed, x.name, y.name)
    point = np.zeros(1)
    boot = np.zeros(reps)
    for g in games:
        xg, yg = x.runs[g], y.runs[g]  # (n,), (m,)
        point += _pairwise(xg[None], yg[None])
        boot += _pairwise(
            stratified_resample(xg, np.array([xg.size]), reps, rng),  # (reps, n)
            stratified_resample(yg, np.array([yg.size]), reps, rng),  # (reps, m)
        )
    return float(point[0] / len(games)), percentile_ci(boot / len(games), confidence)
