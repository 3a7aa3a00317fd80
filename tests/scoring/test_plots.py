"""The paper's figures: valid PNGs for the baselines and edge cases, per-game normalisation, Sym-HNS iso-curves."""

from __future__ import annotations

from pathlib import Path

import matplotlib.image
import numpy as np
import pytest

from jedi.games import games
from jedi.scoring.io import load_baselines
from jedi.scoring.plots import normalized_game_scores, sym_hns_isocurve, write_plots
from jedi.scoring.scores import MethodScores
from jedi.scoring.summary import summarize_all

FIGURES = ["t_plot.png", "per_game.png", "aggregates.png", "profiles.png", "task_features.png"]
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
REPS = 200  # bootstrap resamples: enough for the figures' shapes, fast enough for the test suite


def assert_valid_pngs(paths: list[Path], out_dir: Path) -> None:
    """All five figures written into out_dir, each a readable PNG larger than 200 x 200 pixels."""
    assert paths == [out_dir / name for name in FIGURES]
    for path in paths:
        assert path.read_bytes()[:8] == PNG_SIGNATURE, path
        image = matplotlib.image.imread(path)
        assert image.shape[0] > 200 and image.shape[1] > 200, (path, image.shape)


def test_baseline_figures(tmp_path: Path, split) -> None:
    methods = load_baselines()
    summary = summarize_all(methods, split, reps=REPS)
    out_dir = tmp_path / "new" / "plots"  # created by write_plots
    assert_valid_pngs(write_plots(methods, split, summary, out_dir, reps=REPS), out_dir)


def test_two_methods_one_on_six_games(tmp_path: Path, split) -> None:
    rng = np.random.default_rng(0)
    full = MethodScores.from_runs("Full", {g: rng.gamma(1.5, 0.6, 5) for g in games()}, raw=False)
    six = split.agent_optimal[:3] + split.human_optimal[:3]
    partial = MethodScores.from_runs("Six games", {g: rng.normal(0.8, 0.3, 3) for g in six}, raw=False)
    methods = [full, partial]
    summary = summarize_all(methods, split, reps=REPS)
    assert_valid_pngs(write_plots(methods, split, summary, tmp_path, reps=REPS), tmp_path)


def test_undefined_sym_hns_and_means_only(tmp_path: Path, split) -> None:
    runs = {**{g: [1.5, 1.7, 1.6] for g in split.agent_optimal}, **{g: [-0.2, -0.1, -0.15] for g in split.human_optimal}}
    negative = MethodScores.from_runs("Negative HO", runs, raw=False)
    means_only = MethodScores.from_means("Means only", {g: 0.4 for g in games()}, raw=False)
    methods = [negative, means_only]
    summary = summarize_all(methods, split, reps=REPS)
    assert summary["methods"]["Negative HO"]["sym_hns"] is None
    assert summary["methods"]["Negative HO"]["human_optimal"]["mean"] < 0
    assert_valid_pngs(write_plots(methods, split, summary, tmp_path, reps=REPS), tmp_path)


def test_normalized_game_scores(split) -> None:
    beaten, unbeaten = split.agent_optimal[0], split.human_optimal[0]
    a = MethodScores.from_means("A", {beaten: 2.0, unbeaten: 0.3}, raw=False)
    b = MethodScores.from_means("B", {beaten: 1.5, unbeaten: 0.5, split.human_optimal[1]: 0.2}, raw=False)
    table = normalized_game_scores([a, b], split)
    assert list(table) == [beaten, unbeaten, split.human_optimal[1]]  # AO games first, unscored games left out
    assert table[beaten] == {"A": 1.0, "B": 0.75}  # the best method beats humans: it gets exactly 1
    assert table[unbeaten] == {"A": 0.3, "B": 0.5}  # every method below human: the HNS itself
    assert table[split.human_optimal[1]] == {"B": 0.2}  # a game a method lacks has no entry for it


def test_normalized_baselines_at_most_one(split) -> None:
    methods = load_baselines()
    table = normalized_game_scores(methods, split)
    assert list(table) == [*split.agent_optimal, *split.human_optimal]
    for game, row in table.items():
        assert max(row.values()) <= 1.0
        best = max(m.game_means[game] for m in methods)
        if best > 1.0:
            assert max(row.values()) == 1.0
        else:
            assert row == {m.name: m.game_means[game] for m in methods}


@pytest.mark.parametrize("s", [0.1, 0.25, 0.5, 1.0, 2.0])
def test_sym_hns_isocurve_has_harmonic_mean_s(s: float) -> None:
    x = s / 2 + np.geomspace(1e-3, 10.0, 50) * s  # (50,) all right of the asymptote x = s/2
    y = sym_hns_isocurve(s, x)
    np.testing.assert_allclose(2 * x * y / (x + y), s, rtol=1e-12)
    assert isinstance(sym_hns_isocurve(s, s), float)
    assert np.isnan(sym_hns_isocurve(s, s / 2)) and np.isnan(sym_hns_isocurve(s, -1.0))
