"""tools/analysis/mixed_policies.py: a policy uniformly random over a subset of actions, mixed with uniform play."""

from __future__ import annotations

import math

import numpy as np
import pytest

from jedi.envs.episodes import evaluate
from tools.analysis import mixed_policies as mp
from tools.analysis.reference_policies import ConstantPolicy


def test_the_entropy_of_a_mixture_by_hand():
    assert mp.mixed_entropy(2, 18, 1.0) == pytest.approx(math.log(2))
    assert mp.mixed_entropy(5, 18, 0.0) == pytest.approx(math.log(18))
    inside, outside = 0.9 / 3 + 0.1 / 18, 0.1 / 18  # 3 actions of 18 at p = 0.9
    by_hand = -(3 * inside * math.log(inside) + 15 * outside * math.log(outside))
    assert mp.mixed_entropy(3, 18, 0.9) == pytest.approx(by_hand)


def test_a_one_action_subset_plays_as_that_constant_action_on_the_same_episodes():
    rows = mp.measure("Catch", ["NOOP", "left,RIGHT"], [1.0], episodes=3, num_envs=2)
    constant = evaluate(ConstantPolicy(1), "Catch", episodes=3, num_envs=2, seed=0)
    assert rows[0]["returns"] == [float(r) for r in constant] and rows[0]["entropy"] == 0.0
    assert rows[1]["entropy_fraction"] == pytest.approx(math.log(2) / math.log(3))
    assert "LEFT,RIGHT" in rows[1]["policy"] and rows[0]["mean_return"] == pytest.approx(np.mean(constant))


def test_the_mixture_acts_within_the_subset_at_rate_p():
    policy = mp.MixedPolicy([4, 7], 18, 0.75, seed=0)
    actions = np.concatenate([policy.act(np.zeros((100, 1)), np.zeros(100, bool)) for _ in range(100)])
    outside = ~np.isin(actions, [4, 7])
    assert abs(outside.mean() - 0.25 * 16 / 18) < 0.02 and set(np.unique(actions)) == set(range(18))


def test_an_unknown_action_is_one_line_naming_the_games_actions(capsys):
    assert mp.main(["Catch", "--subsets", "UPLEFT"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("mixed_policies: error: unknown actions ['UPLEFT']") and "LEFT, NOOP, RIGHT" in err
    assert "\n" not in err
