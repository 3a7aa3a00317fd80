"""The paper's figures: what each draws, read back from its Figure (bar heights, points, lines, intervals) against the
numbers recomputed from the scores it is drawn from, for the baselines and edge cases; valid PNGs; per-game
normalisation; Sym-HNS iso-curves."""

from __future__ import annotations

from pathlib import Path

import matplotlib.image
import numpy as np
import pytest
from matplotlib.collections import LineCollection
from matplotlib.container import BarContainer, ErrorbarContainer
from matplotlib.figure import Figure
from scipy.stats import trim_mean

from jedi.games import games
from jedi.scoring import plots
from jedi.scoring.io import load_baselines
from jedi.scoring.plots import normalized_game_scores, sym_hns_isocurve, write_plots
from jedi.scoring.profiles import FULL_TAUS, TRUNCATED_TAUS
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


def written(monkeypatch, methods: list[MethodScores], split, summary: dict, out_dir: Path) -> dict[str, Figure]:
    """`write_plots` into out_dir, checked to write the five PNGs; the Figures it saved, by file name."""
    drawn: dict[str, Figure] = {}
    draw = plots.draw_figures

    def keep(*args, **kwargs) -> dict[str, Figure]:
        drawn.update(draw(*args, **kwargs))
        return drawn

    monkeypatch.setattr(plots, "draw_figures", keep)
    assert_valid_pngs(write_plots(methods, split, summary, out_dir, reps=REPS), out_dir)
    assert list(drawn) == FIGURES
    return drawn


def subset_mean(m: MethodScores, games_: list[str]) -> float:
    """The mean over the method's scored games of a subset of its per-game mean HNS."""
    return float(np.mean([m.game_means[g] for g in games_ if g in m.game_means]))


def check_t_plot(fig: Figure, methods: list[MethodScores], split) -> None:
    """One point per method at (HO mean, AO mean), labelled with the method's name."""
    (ax,) = fig.axes
    points = [c.lines[0] for c in ax.containers if isinstance(c, ErrorbarContainer)]
    assert len(points) == len(methods)
    for m, line in zip(methods, points, strict=True):
        drawn = (float(np.atleast_1d(line.get_xdata())[0]), float(np.atleast_1d(line.get_ydata())[0]))
        assert drawn == pytest.approx((subset_mean(m, split.human_optimal), subset_mean(m, split.agent_optimal))), m.name
    assert {m.name for m in methods} <= {t.get_text() for t in ax.texts}


def check_per_game(fig: Figure, methods: list[MethodScores], split) -> None:
    """A bar per method and scored game (AO games, then HO): its mean HNS over max(best method's, 1)."""
    (ax,) = fig.axes
    names = [g for g in (*split.agent_optimal, *split.human_optimal) if any(g in m.game_means for m in methods)]
    assert [t.get_text() for t in ax.get_xticklabels()] == names
    containers = [c for c in ax.containers if isinstance(c, BarContainer)]
    assert [c.get_label() for c in containers] == [m.name for m in methods]
    for m, bars in zip(methods, containers, strict=True):
        drawn = {names[round(b.get_x() + b.get_width() / 2)]: b.get_height() for b in bars}  # the group under the tick
        best = {g: max(1.0, *(o.game_means[g] for o in methods if g in o.game_means)) for g in names}
        assert drawn == pytest.approx({g: m.game_means[g] / best[g] for g in names if g in m.game_means}), m.name


def expected_aggregates(m: MethodScores, games_: list[str]) -> dict[str, float | None]:
    """The four metrics of a method on a subset, computed here: mean and median of the per-game means; the IQM
    (scipy's 25% trimmed mean) and the optimality gap of the pooled runs (None without runs)."""
    present = [g for g in games_ if g in m.game_means]
    means = np.array([m.game_means[g] for g in present])
    runs = np.concatenate([m.runs[g] for g in present]) if m.has_runs else None
    return {"mean": float(means.mean()), "median": float(np.median(means)),
            "iqm": None if runs is None else float(trim_mean(runs, 0.25)),
            "optimality_gap": None if runs is None else float(1 - np.minimum(runs, 1).mean())}


def check_aggregates(fig: Figure, methods: list[MethodScores], split, summary: dict) -> None:
    """Per subset and metric, each method's row: a bar over its CI and a tick at its value (a marker without a CI)."""
    subsets = {"Full": list(games()), "Agent-Optimal": split.agent_optimal, "Human-Optimal": split.human_optimal}
    keys = dict(zip(subsets, ("all", "agent_optimal", "human_optimal"), strict=True))
    assert [sub.get_suptitle() for sub in fig.subfigs] == list(subsets)
    rows = {len(methods) - 1 - i: m for i, m in enumerate(methods)}  # the first method on top
    for sub, (title, games_) in zip(fig.subfigs, subsets.items(), strict=True):
        axes = sub.get_axes()
        assert [ax.get_title() for ax in axes] == ["Mean", "Median", "IQM", "Optimality Gap"]
        for ax, metric in zip(axes, ("mean", "median", "iqm", "optimality_gap"), strict=True):
            spans = {round(r.get_y() + r.get_height() / 2): (r.get_x(), r.get_x() + r.get_width()) for r in ax.patches}
            ticks = {round(seg[:, 1].mean()): seg[0, 0] for c in ax.collections if isinstance(c, LineCollection)
                     for seg in c.get_segments()}
            markers = {round(line.get_ydata()[0]): line.get_xdata()[0] for line in ax.get_lines()}
            for y, m in rows.items():
                value, ci = expected_aggregates(m, games_)[metric], summary["methods"][m.name][keys[title]][f"{metric}_ci"]
                if value is None:
                    assert y not in spans and y not in ticks and y not in markers, (title, metric, m.name)
                elif ci is None:
                    assert markers[y] == pytest.approx(value) and y not in spans, (title, metric, m.name)
                else:
                    assert ticks[y] == pytest.approx(value) and spans[y] == pytest.approx(ci), (title, metric, m.name)


def check_profiles(fig: Figure, methods: list[MethodScores]) -> None:
    """One line per method with runs: the fraction of all its runs above each tau, on both tau ranges."""
    scored = [m for m in methods if m.has_runs]
    for ax, taus in zip(fig.axes[:2], (FULL_TAUS, TRUNCATED_TAUS), strict=True):
        lines = ax.get_lines()
        assert [line.get_label() for line in lines] == [m.name for m in scored]
        for m, line in zip(scored, lines, strict=True):
            runs = np.concatenate(list(m.runs.values()))
            np.testing.assert_array_equal(line.get_xdata(), taus)
            np.testing.assert_array_equal(line.get_ydata(), [np.count_nonzero(runs > t) / runs.size for t in taus])
    left_out = [m.name for m in methods if not m.has_runs]
    if scored and left_out:
        assert fig.legends[0].get_title().get_text() == f"Left out (per-game means only, no runs): {', '.join(left_out)}"


def check_task_features(fig: Figure, methods: list[MethodScores]) -> None:
    """Per panel, two bars per method: its mean HNS over the games with >= 18 actions and < 18 (Shooter and not)."""
    table = games()
    panels = ([[g for g, t in table.items() if t.num_actions >= 18], [g for g, t in table.items() if t.num_actions < 18]],
              [[g for g, t in table.items() if t.shooter], [g for g, t in table.items() if not t.shooter]])
    for ax, groups in zip(fig.axes[:2], panels, strict=True):
        drawn = {}
        for bar in ax.patches:
            centre = bar.get_x() + bar.get_width() / 2  # method i's two bars at i - 0.19 and i + 0.19
            drawn[methods[round(centre)].name, int(centre > round(centre))] = bar.get_height()
        expected = {(m.name, k): float(np.mean([m.game_means[g] for g in group if g in m.game_means]))
                    for m in methods for k, group in enumerate(groups) if any(g in m.game_means for g in group)}
        assert drawn == pytest.approx(expected)
        assert sorted(t.get_text() for t in ax.texts) == sorted(f"{v:.2f}" for v in drawn.values())  # the bar labels


def check_figures(figures: dict[str, Figure], methods: list[MethodScores], split, summary: dict) -> None:
    """Every figure against the scores it is drawn from."""
    check_t_plot(figures["t_plot.png"], methods, split)
    check_per_game(figures["per_game.png"], methods, split)
    check_aggregates(figures["aggregates.png"], methods, split, summary)
    check_profiles(figures["profiles.png"], methods)
    check_task_features(figures["task_features.png"], methods)


def test_baseline_figures(tmp_path: Path, split, monkeypatch) -> None:
    methods = load_baselines()
    summary = summarize_all(methods, split, reps=REPS)
    out_dir = tmp_path / "new" / "plots"  # created by write_plots
    check_figures(written(monkeypatch, methods, split, summary, out_dir), methods, split, summary)


def test_two_methods_one_on_six_games(tmp_path: Path, split, monkeypatch) -> None:
    rng = np.random.default_rng(0)
    full = MethodScores.from_runs("Full", {g: rng.gamma(1.5, 0.6, 5) for g in games()}, raw=False)
    six = split.agent_optimal[:3] + split.human_optimal[:3]
    partial = MethodScores.from_runs("Six games", {g: rng.normal(0.8, 0.3, 3) for g in six}, raw=False)
    methods = [full, partial]
    summary = summarize_all(methods, split, reps=REPS)
    check_figures(written(monkeypatch, methods, split, summary, tmp_path), methods, split, summary)


def test_undefined_sym_hns_and_means_only(tmp_path: Path, split, monkeypatch) -> None:
    runs = {**{g: [1.5, 1.7, 1.6] for g in split.agent_optimal}, **{g: [-0.2, -0.1, -0.15] for g in split.human_optimal}}
    negative = MethodScores.from_runs("Negative HO", runs, raw=False)
    means_only = MethodScores.from_means("Means only", {g: 0.4 for g in games()}, raw=False)
    methods = [negative, means_only]
    summary = summarize_all(methods, split, reps=REPS)
    assert summary["methods"]["Negative HO"]["sym_hns"] is None
    assert summary["methods"]["Negative HO"]["human_optimal"]["mean"] < 0
    check_figures(written(monkeypatch, methods, split, summary, tmp_path), methods, split, summary)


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
