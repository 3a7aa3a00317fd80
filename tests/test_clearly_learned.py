"""The learning rule (jedi/scoring/learned.py), its per-run table (tools/analysis/clearly_learned.py) and the reference
policies it compares with (tools/analysis/reference_policies.py)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from jedi.games import games
from jedi.scoring import learned
from jedi.scoring.hns import hns
from tools.analysis import clearly_learned as cl
from tools.analysis import reference_policies as rp


def test_the_margin_is_a_hundredth_of_the_human_random_gap_of_the_published_scores():
    g = games()["KungFuMaster"]
    assert learned.margin("KungFuMaster") == pytest.approx(0.01 * (g.human - g.random))
    assert learned.margin("kung_fu_master") == learned.margin("KungFuMaster")


def test_the_lower_bound_of_constant_samples_is_their_difference():
    assert learned.difference_lower_bound([7.0] * 100, [2.0] * 100) == 5.0


def test_the_lower_bound_is_the_normal_one_and_resamples_the_two_samples_independently():
    rng = np.random.default_rng(1)
    reference = rng.normal(0.0, 10.0, size=100)
    run = reference + 5.0  # the same episodes shifted: a paired resampling would give exactly 5
    bound = learned.difference_lower_bound(run, reference)
    sd = np.sqrt(np.var(run) / 100 + np.var(reference) / 100)  # the standard error of the difference of means
    assert bound == pytest.approx(5.0 - 1.96 * sd, abs=0.15 * sd)
    assert bound == learned.difference_lower_bound(run, reference)  # seeded: the same verdict every time


def test_a_run_learns_only_when_it_clears_both_references_by_the_margin():
    m = learned.margin("KungFuMaster")  # about 225
    random, constant = [300.0] * 50 + [400.0] * 50, [0.0] * 100
    above = [350.0 + m + 60.0] * 50 + [350.0 + m + 40.0] * 50  # its mean 350 + m + 50 over random's
    verdict = learned.learned("KungFuMaster", above, {"random": random, "best_constant": constant})
    assert verdict["learned"] and min(verdict["lower_bounds"].values()) > m
    # a constant action as good as the run: not learned, however far it is above random
    verdict = learned.learned("KungFuMaster", above, {"random": random, "best_constant": above})
    assert not verdict["learned"] and verdict["lower_bounds"]["best_constant"] < 0 < verdict["lower_bounds"]["random"]
    # above random, but by less than the margin
    close = [350.0 + m / 2] * 100
    assert not learned.learned("KungFuMaster", close, {"random": random, "best_constant": constant})["learned"]
    with pytest.raises(KeyError, match="best_constant"):
        learned.learned("KungFuMaster", above, {"random": random})


def references(game: str, random: list[float], constant: list[float], action: str = "UPLEFT") -> dict:
    """A reference file's entry, as reference_policies.py writes it."""
    return {game: {"random": rp.summary(game, "random", random, 0),
                   "best_constant": rp.summary(game, f"constant {action}", constant, 0) | {"action": 3}}}


def test_a_runs_row_has_its_mean_interval_hns_bounds_verdict_and_wall_time(tmp_path):
    returns = [1000.0] * 50 + [1100.0] * 50
    scores = {"method": "JEDI", "game": "RoadRunner", "seed": 2, "env_steps": 20_000, "episode_returns": returns,
              "train_s": 3000.0, "evaluation_s": 600.0}
    (tmp_path / "a").mkdir()
    (tmp_path / "a" / "scores.json").write_text(json.dumps(scores))
    refs = references("RoadRunner", [0.0] * 90 + [300.0] * 10, [965.0] * 100)
    [row] = [cl.run_row(s, refs) for s in cl.find_scores([tmp_path])]
    assert row["mean_return"] == 1050.0 and row["hns"] == hns("RoadRunner", 1050.0)
    low, high = row["mean_ci"]
    assert low < 1050.0 < high
    # 85 above the constant's 965: more than RoadRunner's margin (about 79) on average, but not at the 2.5% quantile
    assert row["lower_bounds"]["best_constant"] < row["margin"] < 85 and not row["learned"]
    assert row["wall_s"] == 3600.0
    line = cl.table([row]).splitlines()[-1]
    assert line.startswith("| JEDI | RoadRunner | 2 | 20,000 | 1050.0 [") and line.endswith("| no | 60 min |")
    assert "(constant UPLEFT: 965.0)" in line


def test_games_missing_from_the_references_are_measured_once_and_kept(tmp_path, monkeypatch):
    # measure_game is replaced: a real measurement takes minutes (it is run for real, at 1 episode, below)
    measured = []

    def fake_measure(game, episodes, screen, num_envs):
        measured.append((game, episodes))
        return references(game, [0.0] * episodes, [1.0] * episodes)[game]

    monkeypatch.setattr(cl, "measure_game", fake_measure)
    path = tmp_path / "refs.json"
    path.write_text(json.dumps(references("Pong", [-21.0], [-20.0])))
    refs = cl.load_references(path, ["Boxing", "Pong", "Boxing"], episodes=100)
    assert measured == [("Boxing", 100)] and set(refs) == {"Pong", "Boxing"}
    assert set(json.loads(path.read_text())) == {"Pong", "Boxing"}
    cl.load_references(path, ["Boxing"], episodes=100)
    assert measured == [("Boxing", 100)]


def test_the_best_constant_action_is_the_best_screen_measured_again_on_the_test_episodes(capsys, tmp_path):
    out = tmp_path / "refs.json"
    out.write_text(json.dumps({"Boxing": {"kept": True}}))
    assert rp.main(["--games", "Pong", "--episodes", "2", "--screen", "1", "--num-envs", "2", "--out", str(out)]) == 0
    result = json.loads(out.read_text())
    assert result["Boxing"] == {"kept": True}  # the file's other games are kept
    pong = result["Pong"]
    screens = pong["constant_screen"]
    assert len(screens) == 6 and pong["best_constant"]["policy"] == f"constant {max(screens, key=screens.get)}"
    for name in ("random", "best_constant"):
        assert pong[name]["test_seed"] == 0 and len(pong[name]["returns"]) == 2
        assert all(-21 <= r <= 21 for r in pong[name]["returns"])
    printed = capsys.readouterr().out
    returns = ", ".join(f"{r:g}" for r in pong["random"]["returns"])
    assert f"Pong, random, episodes k = 0..1 (seed 0 + k): {returns}" in printed


def test_an_unknown_game_is_one_line_and_exit_2(capsys):
    assert rp.main(["--games", "Pongg"]) == 2
    assert len(capsys.readouterr().err.strip().splitlines()) == 1


def test_a_malformed_scores_file_is_a_one_line_error_naming_it(tmp_path, capsys):
    (tmp_path / "run").mkdir()
    (tmp_path / "run" / "scores.json").write_text("[1, 2")
    assert cl.main([str(tmp_path), "--references", str(tmp_path / "references.json")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and str(tmp_path / "run" / "scores.json") in err and "not JSON" in err
    assert not (tmp_path / "references.json").exists()  # nothing measured, nothing written
