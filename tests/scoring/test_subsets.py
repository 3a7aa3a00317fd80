"""The Agent-Optimal / Human-Optimal split derived by the paper's rule."""

import pytest

from jedi.games import games
from jedi.scoring.hns import hns
from jedi.scoring.subsets import average_agent_scores, derive_split


def test_rule_reproduces_paper_subset_for_all_26_games(split):
    assert len(split.agent_optimal) == len(split.human_optimal) == 13
    for g in games().values():
        assert (g.name in split.agent_optimal) == (g.paper_subset == "AO"), g.name


def test_threshold_is_a_parameter():
    avg = average_agent_scores()
    # Freeway's average-agent HNS is 0.751: just above the paper's threshold.
    assert hns("Freeway", avg["Freeway"]) == pytest.approx(0.751, abs=1e-3)
    assert "Freeway" in derive_split(0.75).agent_optimal
    assert "Freeway" in derive_split(0.76).human_optimal
    assert len(derive_split(0.0).agent_optimal) == 26


def test_subsets_keep_task_order(split):
    order = list(games())
    assert list(split.games_of("all")) == order
    assert list(split.agent_optimal) == [g for g in order if g in split.agent_optimal]
    with pytest.raises(ValueError, match="unknown subset"):
        split.games_of("shooters")
