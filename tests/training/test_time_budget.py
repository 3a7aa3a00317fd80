"""A fit with a wall-clock budget (`trainer.max_time`) stops there and is still scored: the same budget per method."""

from __future__ import annotations

import json

import pytest

from tests.helpers import ONE_THREAD, TINY_CATCH, jedi


@pytest.mark.integration
def test_a_fit_stopped_by_max_time_writes_scores_json_at_the_env_steps_it_reached(tmp_path):
    run = tmp_path / "run"
    jedi("fit", "--config", str(TINY_CATCH), "--trainer.default_root_dir", str(run), "--trainer.max_epochs", "1000",
         "--collector.budget", "30000", "--trainer.max_time", "00:00:00:08", "--evaluation.episodes", "3", env=ONE_THREAD)
    scores = json.loads((run / "scores.json").read_text())
    assert len(scores["episode_returns"]) == 3
    assert 90 <= scores["env_steps"] < 30000  # the first epoch's 90 random steps, far from the budget
    assert scores["train_s"] >= 8.0  # it ran until its budget, not until an error
