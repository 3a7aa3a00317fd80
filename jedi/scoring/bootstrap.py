"""Stratified bootstrap over runs within each game, and percentile confidence intervals."""

from __future__ import annotations

import zlib

import numpy as np

DEFAULT_REPS = 2000
DEFAULT_CONFIDENCE = 0.95


def method_rng(seed: int, *names: str) -> np.random.Generator:
    """A generator per (seed, method names): a method's CIs do not depend on which others are scored."""
    return np.random.default_rng([seed, *(zlib.crc32(n.encode()) for n in names)])


def stratified_resample(runs: np.ndarray, counts: np.ndarray, reps: int, rng: np.random.Generator) -> np.ndarray:
    """`reps` resamples of runs stored game after game; each game's runs are drawn from its own runs."""
    offsets = np.concatenate([[0], np.cumsum(counts)[:-1]])  # (n_games,)
    start = np.repeat(offsets, counts)  # (n,) first run of each run's game
    size = np.repeat(counts, counts)  # (n,) run count of each run's game
    idx = start + (rng.random((reps, runs.size)) * size).astype(np.intp)  # (reps, n)
    return runs[idx]  # (reps, n)


def percentile_ci(stats: np.ndarray, confidence: float = DEFAULT_CONFIDENCE) -> list[float] | None:
    """[low, high] percentile interval over resamples (axis 0), NaNs ignored; None if all are NaN."""
    stats = np.asarray(stats, dtype=float)
    if np.all(np.isnan(stats)):
        return None
    tail = 50 * (1 - confidence)
    low, high = np.nanpercentile(stats, [tail, 100 - tail], axis=0)
    return np.stack([low, high], axis=-1).tolist()
