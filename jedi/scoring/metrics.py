"""Aggregate metrics over games, batched over bootstrap resamples (docs/scoring.md, as rliable)."""

from __future__ import annotations

import numpy as np

GAMMA = 1.0  # optimality-gap threshold (HNS of a human)


def trim_mean(x: np.ndarray, proportion: float = 0.25) -> np.ndarray:
    """Mean of the last axis with `proportion` cut from each end (scipy.stats.trim_mean's rule)."""
    n = x.shape[-1]
    low = int(proportion * n)
    high = n - low
    if low >= high:
        raise ValueError(f"trim_mean: proportion {proportion} leaves nothing of {n} values")
    part = np.partition(x, (low, high - 1), axis=-1)  # (..., n)
    return part[..., low:high].mean(axis=-1)


def iqm(runs: np.ndarray) -> np.ndarray:
    """Interquartile mean of all runs of all games pooled; runs: (batch, n_runs_total)."""
    return trim_mean(runs, 0.25)


def optimality_gap(runs: np.ndarray, gamma: float = GAMMA) -> np.ndarray:
    """gamma - mean(min(HNS, gamma)) over all runs pooled, no clamp at 0; runs: (batch, n)."""
    return gamma - np.minimum(runs, gamma).mean(axis=-1)


def game_means(runs: np.ndarray, counts: np.ndarray) -> np.ndarray:
    """Per-game mean of runs stored game after game; runs: (batch, n) -> (batch, n_games)."""
    offsets = np.concatenate([[0], np.cumsum(counts)[:-1]])  # (n_games,)
    return np.add.reduceat(runs, offsets, axis=-1) / counts


def sym_hns(mu_ao: np.ndarray | float, mu_ho: np.ndarray | float) -> np.ndarray:
    """Harmonic mean of the AO and HO mean HNS; NaN where either mean is <= 0 (undefined)."""
    mu_ao, mu_ho = np.asarray(mu_ao, dtype=float), np.asarray(mu_ho, dtype=float)
    defined = (mu_ao > 0) & (mu_ho > 0)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(defined, 2 * mu_ao * mu_ho / (mu_ao + mu_ho), np.nan)


def asymmetry(mu_ao: np.ndarray | float, mu_ho: np.ndarray | float) -> np.ndarray:
    """The asymmetry ratio mu(AO) / mu(HO); NaN where mu(HO) <= 0."""
    mu_ao, mu_ho = np.asarray(mu_ao, dtype=float), np.asarray(mu_ho, dtype=float)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(mu_ho > 0, mu_ao / mu_ho, np.nan)
