"""Aggregates of the full benchmark and the subsets, CIs and their reproducibility."""

import numpy as np
import pytest

from jedi.games import games
from jedi.scoring import metrics
from jedi.scoring.scores import MethodScores
from jedi.scoring.summary import IncompleteScoresError, summarize, summarize_all


def test_reproduces_every_paper_aggregate(baselines, split, paper_aggregates):
    doc = summarize_all(list(baselines.values()), split)
    assert {row["method"] for row in paper_aggregates} == set(baselines)  # every method's printed aggregates
    for row in paper_aggregates:
        value = doc["methods"][row["method"]][row["subset"]][row["metric"]]
        if row["metric"] == "superhuman":
            assert value == int(row["value"]), row
        else:
            # the paper prints three decimals
            assert f"{value:.3f}" == row["value"], row


def test_sym_hns_and_asymmetry_follow_the_subset_means(baselines, split):
    s = summarize(baselines["JEDI"], split)
    mu_ao, mu_ho = s["agent_optimal"]["mean"], s["human_optimal"]["mean"]
    assert s["sym_hns"] == pytest.approx(2 * mu_ao * mu_ho / (mu_ao + mu_ho))
    assert s["asymmetry"] == pytest.approx(mu_ao / mu_ho)
    assert s["sym_hns_ci"][0] < s["sym_hns"] < s["sym_hns_ci"][1]


def test_cis_bracket_the_point_and_are_seeded(baselines, split):
    a = summarize(baselines["DIAMOND"], split, seed=3)
    b = summarize(baselines["DIAMOND"], split, seed=3)
    c = summarize(baselines["DIAMOND"], split, seed=4)
    assert a == b
    assert a["all"]["iqm_ci"] != c["all"]["iqm_ci"]
    for subset in ("all", "agent_optimal", "human_optimal"):
        for m in ("iqm", "optimality_gap"):
            low, high = a[subset][f"{m}_ci"]
            assert low < a[subset][m] < high


def test_a_methods_cis_do_not_depend_on_the_other_methods(baselines, split):
    alone = summarize_all([baselines["JEDI"]], split)["methods"]["JEDI"]
    together = summarize_all(list(baselines.values()), split)["methods"]["JEDI"]
    assert alone == together


def test_higher_confidence_gives_wider_intervals(baselines, split):
    narrow = summarize(baselines["STORM"], split, confidence=0.5)["all"]["mean_ci"]
    wide = summarize(baselines["STORM"], split, confidence=0.99)["all"]["mean_ci"]
    assert wide[0] < narrow[0] < narrow[1] < wide[1]


def test_means_only_method_has_no_run_metrics(baselines, split):
    s = summarize(baselines["SimPLE"], split)
    assert s["all"]["mean"] == pytest.approx(0.332, abs=5e-4)
    assert s["all"]["iqm"] is None and s["all"]["mean_ci"] is None and s["sym_hns_ci"] is None


def _synthetic(n_runs_per_game: dict[str, int], seed: int = 0) -> MethodScores:
    rng = np.random.default_rng(seed)
    return MethodScores.from_runs("X", {g: rng.normal(0.5, 0.3, n) for g, n in n_runs_per_game.items()}, raw=False)


@pytest.mark.parametrize("n", [1, 3, 120])
def test_any_number_of_runs_per_game(split, n):
    m = _synthetic({g: n for g in games()})
    s = summarize(m, split, reps=500)
    runs, _ = m.flat_runs(games())
    assert s["all"]["n_runs"] == 26 * n
    assert s["all"]["iqm"] == pytest.approx(metrics.trim_mean(runs, 0.25))
    if n == 1:  # one run per game: every resample is the data itself
        assert s["all"]["iqm_ci"][0] == pytest.approx(s["all"]["iqm"])
        assert s["all"]["iqm_ci"][1] == pytest.approx(s["all"]["iqm"])


def test_ragged_runs_weight_each_game_equally_in_the_mean(split):
    ao, ho = split.agent_optimal[0], split.human_optimal[0]
    m = MethodScores.from_runs("X", {ao: [1.0] * 9 + [3.0], ho: [0.5]}, raw=False)
    s = summarize(m, split, reps=200)
    assert s["agent_optimal"]["mean"] == pytest.approx(1.2)
    assert s["all"]["mean"] == pytest.approx((1.2 + 0.5) / 2)
    assert s["all"]["iqm"] == pytest.approx(1.0)  # pooled runs: 11 values, mostly 1.0


def test_partial_subsets_name_the_missing_games(split):
    chosen = list(split.agent_optimal[:3]) + list(split.human_optimal[:2])
    s = summarize(_synthetic({g: 5 for g in chosen}), split, reps=200)
    assert s["agent_optimal"]["n_games"] == 3
    assert s["human_optimal"]["missing_games"] == list(split.human_optimal[2:])
    assert s["all"]["n_games"] == 5


def test_a_subset_without_any_game_is_an_error(split):
    with pytest.raises(IncompleteScoresError, match="human_optimal"):
        summarize(_synthetic({g: 2 for g in split.agent_optimal}), split)


def test_sym_hns_undefined_is_reported_not_raised(split):
    runs = {g: [2.0] for g in split.agent_optimal} | {g: [-0.1] for g in split.human_optimal}
    s = summarize(MethodScores.from_runs("X", runs, raw=False), split, reps=100)
    assert s["sym_hns"] is None and s["sym_hns_ci"] is None
    assert s["asymmetry"] is None
