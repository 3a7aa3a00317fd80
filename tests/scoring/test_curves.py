"""Learning curves from runs' evaluations.csv: reading, the mean over seeds and its interval, and `jedi report`."""

from __future__ import annotations

import json
from functools import partial
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from jedi.run.scores import EVALUATIONS_FILE, SCORES_FILE, scores_record, write_evaluations, write_json_atomic
from jedi.scoring.curves import Curve, group_curves, mean_curve, read_curves
from jedi.scoring.io import ScoreFileError
from tests.helpers import jedi as jedi_command

jedi = partial(jedi_command, check=False, timeout=120)  # the tests read its exit status


def write_run(run: Path, method: str, game: str, seed: int, env_steps: list[int], returns: list[float],
              seconds_per_step: float = 0.01) -> Path:
    """A run directory with an evaluations.csv of the given points and a scores.json."""
    rows = [{"method": method, "game": game, "seed": seed, "epoch": k + 1, "env_steps": s,
             "train_s": s * seconds_per_step, "episodes": 4, "return_mean": r, "return_std": 0.0}
            for k, (s, r) in enumerate(zip(env_steps, returns, strict=True))]
    write_evaluations(run / EVALUATIONS_FILE, rows)
    write_json_atomic(run / SCORES_FILE, scores_record(method, game, seed, env_steps[-1], [returns[-1]] * 3, [10] * 3))
    return run


def curve(seed: str, x: list[float], y: list[float]) -> Curve:
    return Curve("M", "Pong", seed, np.array(x, float), np.array(x, float) / 100, np.array(y, float))


def test_the_mean_curve_averages_the_seeds_interpolated_onto_their_union_of_env_steps():
    # seed a: 0 at step 0, 10 at step 100; seed b: 20 at 0 and at 50, 40 at 100
    a, b = curve("a", [0, 100], [0, 10]), curve("b", [0, 50, 100], [20, 20, 40])
    x, mean, low, high = mean_curve([a, b], "env_steps", reps=500)
    assert x.tolist() == [0, 50, 100]
    assert mean.tolist() == [10.0, 12.5, 25.0]  # (0+20)/2, (5+20)/2, (10+40)/2
    # resampling two seeds: each mean lies between the seeds' values, and both extremes are drawn
    assert low.tolist() == [0.0, 5.0, 10.0] and high.tolist() == [20.0, 20.0, 40.0]


def test_identical_seeds_give_an_interval_of_zero_width_and_a_seed_counts_only_inside_its_range():
    same = [curve(s, [0, 100], [1, 3]) for s in "abc"]
    _, mean, low, high = mean_curve(same, "env_steps", reps=200)
    assert np.array_equal(mean, low) and np.array_equal(mean, high)
    short, long = curve("a", [0, 50], [4, 4]), curve("b", [0, 100], [0, 10])
    x, mean, _, _ = mean_curve([short, long], "env_steps", reps=200)
    assert x.tolist() == [0, 50, 100] and mean.tolist() == [2.0, 4.5, 10.0]  # at 100 only the long seed


def test_curves_are_read_from_run_directories_and_grouped_by_game_and_method(tmp_path):
    write_run(tmp_path / "a", "JEDI", "pong", 1, [1000, 2000], [-20.0, -18.0])
    write_run(tmp_path / "b", "JEDI", "Pong", 2, [1000, 2000], [-21.0, -15.0])
    write_run(tmp_path / "c", "DIAMOND", "Breakout", 1, [1000], [3.0])
    grouped = group_curves(read_curves([tmp_path]))
    assert list(grouped) == ["Breakout", "Pong"] and list(grouped["Pong"]) == ["JEDI"]
    assert [c.returns.tolist() for c in grouped["Pong"]["JEDI"]] == [[-20.0, -18.0], [-21.0, -15.0]]
    write_run(tmp_path / "copy", "JEDI", "Pong", 2, [1000], [0.0])
    with pytest.raises(ScoreFileError, match="two evaluations.csv files for method JEDI, game Pong, seed 2"):
        group_curves(read_curves([tmp_path]))


@pytest.mark.parametrize(("text", "message"), [
    ("epoch,env_steps\n1,2\n", "missing column 'method'"),
    ("method,game,seed,epoch,env_steps,train_s,episodes,return_mean,return_std\nJEDI,Pong,1,1,abc,1,4,0,0\n",
     "non-numeric value"),
])
def test_a_malformed_evaluations_file_is_a_one_line_report_error(tmp_path, text, message):
    run = write_run(tmp_path / "run", "JEDI", "Pong", 1, [1000], [0.0])
    (run / EVALUATIONS_FILE).write_text(text)
    done = jedi("report", "--runs", str(tmp_path), "--plots", str(tmp_path / "fig"), "--quiet", "--reps", "10")
    assert done.returncode == 2
    (line,) = done.stderr.strip().splitlines()
    assert line.startswith(f"jedi report: error: {run / EVALUATIONS_FILE}: ") and message in line


def test_report_draws_the_learning_curves_of_the_runs_against_env_steps_and_wall_clock(tmp_path):
    for seed, (r1, r2) in enumerate([(-20.0, -18.0), (-21.0, -15.0)], start=1):
        write_run(tmp_path / "runs" / f"pong{seed}", "JEDI", "Pong", seed, [1000, 2000], [r1, r2])
    write_run(tmp_path / "runs" / "alien1", "JEDI", "Alien", 1, [1000, 2000], [200.0, 300.0])  # a Human-Optimal game
    out = tmp_path / "fig"
    done = jedi("report", "--runs", str(tmp_path / "runs"), "--plots", str(out), "--quiet", "--reps", "50",
                "--json", str(tmp_path / "summary.json"))
    assert done.returncode == 0, done.stderr
    for name in ("learning_curves_env_steps.png", "learning_curves_wall_clock.png"):
        assert f"wrote {out / name}" in done.stderr
        with Image.open(out / name) as image:
            width, height = image.size
        assert width > 2 * height  # two games side by side in one row of panels
    assert json.loads((tmp_path / "summary.json").read_text())["methods"]["JEDI"]


def test_the_learning_curves_draw_each_games_mean_over_seeds_against_env_steps_and_hours(tmp_path, monkeypatch):
    from jedi.scoring import curve_plots
    from jedi.scoring.report import main

    returns = {1: (-20.0, -18.0), 2: (-21.0, -15.0)}
    for seed, (r1, r2) in returns.items():
        write_run(tmp_path / "runs" / f"pong{seed}", "JEDI", "Pong", seed, [1000, 2000], [r1, r2], seconds_per_step=0.01)
    write_run(tmp_path / "runs" / "alien1", "JEDI", "Alien", 1, [1000, 3000], [200.0, 300.0], seconds_per_step=0.02)
    drawn = {}
    draw = curve_plots.draw_curve_figures
    monkeypatch.setattr(curve_plots, "draw_curve_figures", lambda *args, **kwargs: drawn.update(draw(*args, **kwargs)) or drawn)
    assert main(["--runs", str(tmp_path / "runs"), "--plots", str(tmp_path / "fig"), "--quiet", "--reps", "50"]) == 0
    pong_mean = [(returns[1][k] + returns[2][k]) / 2 for k in range(2)]
    for name, pong_x, alien_x in (("learning_curves_env_steps.png", [1000, 2000], [1000, 3000]),
                                  ("learning_curves_wall_clock.png", [10 / 3600, 20 / 3600], [20 / 3600, 60 / 3600])):
        panels = {ax.get_title(): ax for ax in drawn[name].axes}
        assert list(panels) == ["Alien", "Pong"]  # one panel per game, sorted
        (pong,), (alien,) = panels["Pong"].get_lines(), panels["Alien"].get_lines()
        assert pong.get_label() == "JEDI (2 seeds)" and alien.get_label() == "JEDI (1 seeds)"
        np.testing.assert_allclose(pong.get_xdata(), pong_x, rtol=1e-12)
        np.testing.assert_allclose(alien.get_xdata(), alien_x, rtol=1e-12)
        assert pong.get_ydata().tolist() == pong_mean and alien.get_ydata().tolist() == [200.0, 300.0]
        assert len(panels["Pong"].collections) == 1 and not panels["Alien"].collections  # a band only over 2+ seeds
