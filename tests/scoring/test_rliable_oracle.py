"""Cross-check against rliable (test-only oracle; it draws from numpy's global RNG, so it is seeded here)."""

import numpy as np
import pytest
from rliable import library as rly
from rliable import metrics as rlm

from jedi.games import games
from jedi.scoring.improvement import probability_of_improvement
from jedi.scoring.profiles import FULL_TAUS, TRUNCATED_TAUS, performance_profile
from jedi.scoring.scores import MethodScores
from jedi.scoring.summary import summarize

REPS = 4000
RLIABLE_FUNCS = {
    "mean": rlm.aggregate_mean,
    "median": rlm.aggregate_median,
    "iqm": rlm.aggregate_iqm,
    "optimality_gap": rlm.aggregate_optimality_gap,
}


def _matrix(m: MethodScores, names: list[str]) -> np.ndarray:
    """runs x games, as rliable wants it."""
    return np.stack([m.runs[g] for g in names], axis=1)  # (n_runs, n_games)


@pytest.mark.parametrize("method", ["IRIS", "DIAMOND", "JEDI"])
@pytest.mark.parametrize("subset", ["all", "agent_optimal", "human_optimal"])
def test_points_and_cis_match_rliable(baselines, split, method, subset):
    runs_only = MethodScores.from_runs(method, baselines[method].runs, raw=False)  # means from the runs, as rliable
    x = _matrix(runs_only, list(split.games_of(subset)))
    np.random.seed(0)
    func = lambda s: np.array([f(s) for f in RLIABLE_FUNCS.values()])  # noqa: E731
    points, intervals = rly.get_interval_estimates({method: x}, func, reps=REPS)
    ours = summarize(runs_only, split, reps=REPS)[subset]
    for i, name in enumerate(RLIABLE_FUNCS):
        assert ours[name] == pytest.approx(points[method][i], abs=1e-12), name
        low, high = intervals[method][:, i]
        # two independent Monte Carlo estimates of the same percentiles: agree to a small share of the width
        # seeded, so deterministic; a 90% CI would be ~0.07 widths off. The median's bootstrap distribution is
        # lumpy (a few distinct values), so its percentiles jump: it gets a looser bound.
        tolerance = (0.15 if name == "median" else 0.05) * (high - low)
        assert ours[f"{name}_ci"][0] == pytest.approx(low, abs=tolerance), name
        assert ours[f"{name}_ci"][1] == pytest.approx(high, abs=tolerance), name


def test_probability_of_improvement_matches_rliable(baselines):
    names = list(games())
    x, y = _matrix(baselines["JEDI"], names), _matrix(baselines["DIAMOND"], names)
    expected = rlm.probability_of_improvement(x, y)
    point, ci = probability_of_improvement(baselines["JEDI"], baselines["DIAMOND"], reps=REPS)
    assert point == pytest.approx(expected)
    assert ci[0] < point < ci[1]
    reverse, _ = probability_of_improvement(baselines["DIAMOND"], baselines["JEDI"], reps=10)
    assert point + reverse == pytest.approx(1.0)


@pytest.mark.parametrize("taus", [FULL_TAUS, TRUNCATED_TAUS])
def test_performance_profile_matches_rliable(baselines, taus):
    names = list(games())
    np.random.seed(0)
    points, bands = rly.create_performance_profile({"STORM": _matrix(baselines["STORM"], names)}, taus, reps=REPS)
    ours, band = performance_profile(baselines["STORM"], taus, reps=REPS)
    np.testing.assert_allclose(ours, points["STORM"])
    np.testing.assert_allclose(band, bands["STORM"].T, atol=0.03)
