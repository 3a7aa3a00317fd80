"""Aggregate metrics: trimmed mean, IQM, optimality gap, Sym-HNS, asymmetry."""

import numpy as np
import pytest
import scipy.stats

from jedi.scoring import metrics


@pytest.mark.parametrize("n", [1, 2, 3, 4, 5, 7, 8, 130, 131])
def test_trim_mean_matches_scipy(n):
    x = np.random.default_rng(n).normal(size=(6, n))
    expected = [scipy.stats.trim_mean(row, 0.25) for row in x]
    np.testing.assert_allclose(metrics.trim_mean(x, 0.25), expected)


def test_iqm_ignores_the_outer_quartiles():
    runs = np.array([[-100.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 1000.0]])
    assert metrics.iqm(runs)[0] == pytest.approx(3.5)  # mean of 2, 3, 4, 5


def test_optimality_gap_caps_at_gamma_but_not_at_zero():
    runs = np.array([[2.0, 1.0, 0.5, -1.0]])
    # min(x, 1) = [1, 1, 0.5, -1] -> mean 0.375 -> gap 0.625 (a 0-clamp would give 0.375 + ... = 0.375)
    assert metrics.optimality_gap(runs)[0] == pytest.approx(0.625)
    assert metrics.optimality_gap(np.array([[-2.0, -2.0]]))[0] == pytest.approx(3.0)


def test_game_means_of_ragged_runs():
    runs = np.array([[1.0, 3.0, 10.0, 0.0, 2.0, 4.0]])
    np.testing.assert_allclose(metrics.game_means(runs, np.array([2, 1, 3])), [[2.0, 10.0, 2.0]])


def test_sym_hns_is_the_harmonic_mean_and_undefined_at_or_below_zero():
    assert metrics.sym_hns(1.0, 1.0) == pytest.approx(1.0)
    assert metrics.sym_hns(2.425, 0.297) == pytest.approx(2 * 2.425 * 0.297 / (2.425 + 0.297))
    assert metrics.sym_hns(3.0, 1.0) < 2.0  # below the arithmetic mean
    out = metrics.sym_hns(np.array([1.0, 1.0, -1.0]), np.array([0.0, -0.5, 1.0]))
    assert np.isnan(out).all()


def test_asymmetry_ratio():
    assert metrics.asymmetry(2.0, 0.5) == pytest.approx(4.0)
    assert np.isnan(metrics.asymmetry(2.0, 0.0))
