"""Two methods on the same games and seeds (tools/analysis/compare_methods.py) and the interval of the difference of
their mean returns (jedi.scoring.learned.difference_interval)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from jedi.scoring import learned
from tools.analysis import compare_methods as cm


def test_the_interval_of_constant_samples_is_their_difference():
    assert learned.difference_interval([7.0] * 100, [2.0] * 100) == [5.0, 5.0]


def test_the_interval_is_the_normal_one_around_the_difference_of_means():
    rng = np.random.default_rng(2)
    other = rng.normal(0.0, 10.0, size=100)
    run = other + 5.0  # shifted episodes: a paired resampling would give exactly [5, 5]
    low, high = learned.difference_interval(run, other)
    sd = np.sqrt(np.var(run) / 100 + np.var(other) / 100)  # the standard error of the difference of means
    assert low == pytest.approx(5.0 - 1.96 * sd, abs=0.15 * sd) and high == pytest.approx(5.0 + 1.96 * sd, abs=0.15 * sd)
    assert low == learned.difference_lower_bound(run, other)  # the rule's lower bound is the interval's low end


def write(path, method: str, game: str, seed: int, returns: list[float], env_steps: int = 20_000) -> None:
    """A run's scores.json, as `jedi fit` writes it (the keys the tables read)."""
    path.mkdir(parents=True)
    (path / "scores.json").write_text(json.dumps({"method": method, "game": game, "seed": seed, "env_steps": env_steps,
                                                  "mean_return": float(np.mean(returns)), "episode_returns": returns}))


def test_each_game_and_seed_with_both_methods_is_a_row_with_the_difference(tmp_path, capsys):
    write(tmp_path / "jedi-1", "JEDI", "KungFuMaster", 1, [900.0] * 50 + [1100.0] * 50)
    write(tmp_path / "pixel-1", "PixelDiffusion", "KungFuMaster", 1, [300.0] * 100, env_steps=5_000)
    write(tmp_path / "jedi-2", "JEDI", "KungFuMaster", 2, [400.0] * 100)
    write(tmp_path / "pixel-2", "PixelDiffusion", "KungFuMaster", 2, [350.0] * 50 + [450.0] * 50)
    write(tmp_path / "jedi-boxing", "JEDI", "Boxing", 1, [1.0] * 100)  # no pixel run: no row
    assert cm.main([str(tmp_path), "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)["pairs"]
    assert [(r["game"], r["seed"]) for r in rows] == [("KungFuMaster", 1), ("KungFuMaster", 2)]
    first, second = rows
    assert first["run"]["mean_return"] == 1000.0 and first["baseline"]["env_steps"] == 5_000
    assert first["difference"] == 700.0 and first["difference_ci"][0] > 600
    assert second["difference"] == 0.0 and second["difference_ci"][0] < 0 < second["difference_ci"][1]
    assert cm.main([str(tmp_path)]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[2].endswith("| yes |") and lines[3].endswith("| no |")  # above only when the interval is


def test_a_malformed_scores_file_or_two_runs_of_a_cell_is_a_one_line_error(tmp_path, capsys):
    write(tmp_path / "a", "JEDI", "KungFuMaster", 1, [1.0])
    write(tmp_path / "b", "JEDI", "KungFuMaster", 1, [2.0])
    assert cm.main([str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "two runs of JEDI on KungFuMaster, seed 1" in err
    (tmp_path / "b" / "scores.json").write_text("{not json")
    assert cm.main([str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and str(tmp_path / "b" / "scores.json") in err
    (tmp_path / "b" / "scores.json").write_text(json.dumps({"method": "JEDI"}))
    assert cm.main([str(tmp_path)]) == 2
    assert "not a run's scores (no 'game')" in capsys.readouterr().err
    assert cm.main([str(tmp_path / "missing")]) == 2
