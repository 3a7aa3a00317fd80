"""The CPU Atari setting's learning rule (jedi/scoring/learned.py), its table (tools/analysis/clearly_learned.py) and
tools/analysis/reference_policies.py."""

from __future__ import annotations

import json

import numpy as np

from jedi.scoring import learned
from jedi.scoring.hns import hns
from tools.analysis import clearly_learned as cl
from tools.analysis import reference_policies as rp


def test_a_game_is_clearly_learned_from_15_episodes_at_its_threshold():
    returns = [1200.0] * 15 + [1199.0] * 85  # the threshold itself counts; 1 below does not
    assert learned.episodes_at_threshold("KungFuMaster", returns) == 15 and learned.clearly_learned("KungFuMaster", returns)
    assert not learned.clearly_learned("KungFuMaster", [1200.0] * 14 + [0.0] * 86)
    assert learned.episodes_at_threshold("Boxing", [12, 11.9, -12, 100]) == 2


def test_a_runs_row_has_its_mean_interval_hns_verdict_and_wall_time(tmp_path):
    returns = [600.0] * 20 + [0.0] * 80
    scores = {"method": "JEDI", "game": "RoadRunner", "seed": 2, "env_steps": 12_900, "episode_returns": returns,
              "train_s": 3000.0, "evaluation_s": 600.0}
    (tmp_path / "a").mkdir()
    (tmp_path / "a" / "scores.json").write_text(json.dumps(scores))
    [row] = [cl.run_row(s) for s in cl.find_scores([tmp_path])]
    assert row["mean_return"] == 120.0 and row["hns"] == hns("RoadRunner", 120.0)
    low, high = row["mean_ci"]
    normal = 2 * 1.96 * 600 * np.sqrt(0.2 * 0.8 / 100)  # the normal interval's width: +-1.96 standard errors
    assert low < 120.0 < high and abs((high - low) / normal - 1) < 0.15
    assert (row["at_threshold"], row["clearly_learned"], row["wall_s"]) == (20, True, 3600.0)
    line = cl.table([row]).splitlines()[-1]
    assert line.startswith("| JEDI | RoadRunner | 2 | 12,900 | 120.0 [") and line.endswith("| 20 / 100 (>= 500) | yes | 60 min |")


def test_the_best_constant_action_is_the_best_screen_measured_again_on_fresh_episodes(capsys):
    assert rp.main(["--games", "Pong", "--episodes", "1", "--screen", "1", "--num-envs", "1", "--json"]) == 0
    result = json.loads(capsys.readouterr().out)["Pong"]
    screens = result["constant_screen"]
    assert len(screens) == 6 and result["best_constant"]["policy"] == f"constant {max(screens, key=screens.get)}"
    assert result["random"]["episodes"] == result["best_constant"]["episodes"] == 1
    assert -21 <= result["random"]["mean_return"] <= 21


def test_an_unknown_game_is_one_line_and_exit_2(capsys):
    assert rp.main(["--games", "Pongg"]) == 2
    assert len(capsys.readouterr().err.strip().splitlines()) == 1
