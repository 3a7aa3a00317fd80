"""Every aggregate of one method for the full benchmark and each subset, with bootstrap CIs."""

from __future__ import annotations

from typing import Any

import numpy as np

from jedi.scoring import metrics
from jedi.scoring.bootstrap import DEFAULT_CONFIDENCE, DEFAULT_REPS, method_rng, percentile_ci, stratified_resample
from jedi.scoring.scores import MethodScores
from jedi.scoring.subsets import SUBSETS, Split

RUN_METRICS = ("mean", "median", "iqm", "optimality_gap")


class IncompleteScoresError(ValueError):
    """A method has no game at all in one of the subsets, so its subset aggregates are undefined."""


def subset_games(scores: MethodScores, split: Split, subset: str) -> tuple[list[str], list[str]]:
    """The games of a subset that the method has scores for, and those it lacks."""
    wanted = split.games_of(subset)
    return [g for g in wanted if g in scores.game_means], [g for g in wanted if g not in scores.game_means]


def run_metrics(runs: np.ndarray, counts: np.ndarray) -> dict[str, np.ndarray]:
    """Run-based metrics of each row of runs: (batch, n) -> {name: (batch,)}."""
    per_game = metrics.game_means(runs, counts)  # (batch, n_games)
    return {
        "mean": per_game.mean(axis=-1),
        "median": np.median(per_game, axis=-1),
        "iqm": metrics.iqm(runs),
        "optimality_gap": metrics.optimality_gap(runs),
    }


def _number(x: np.ndarray | float) -> float | None:
    """A JSON-friendly float; None for an undefined (NaN) value."""
    x = float(x)
    return None if np.isnan(x) else x


def summarize(
    scores: MethodScores,
    split: Split,
    *,
    reps: int = DEFAULT_REPS,
    seed: int = 0,
    confidence: float = DEFAULT_CONFIDENCE,
) -> dict[str, Any]:
    """Aggregates of `all`, `agent_optimal`, `human_optimal`, Sym-HNS and asymmetry, as `jedi report --json`."""
    out: dict[str, Any] = {}
    boot: dict[str, dict[str, np.ndarray]] = {}
    resampled = None
    if scores.has_runs:
        all_games = list(scores.game_means)
        runs, counts = scores.flat_runs(all_games)  # (n,), (n_games,)
        resampled = stratified_resample(runs, counts, reps, method_rng(seed, scores.name))  # (reps, n)
        game_of_run = np.repeat(np.array(all_games), counts)  # (n,)
    for subset in SUBSETS:
        present, missing = subset_games(scores, split, subset)
        if not present:
            raise IncompleteScoresError(f"{scores.name}: no game of subset {subset} is scored (missing: {', '.join(missing)})")
        means = np.array([scores.game_means[g] for g in present])  # (n_games,)
        row: dict[str, Any] = {
            "mean": float(means.mean()),
            "median": float(np.median(means)),
            "iqm": None,
            "optimality_gap": None,
            "superhuman": int((means >= 1.0).sum()),
            "n_games": len(present),
            "n_runs": sum(len(scores.runs[g]) for g in present) if scores.has_runs else None,
            "missing_games": missing,
        }
        for name in RUN_METRICS:
            row[f"{name}_ci"] = None
        if resampled is not None:
            sub_runs, sub_counts = scores.flat_runs(present)
            point = run_metrics(sub_runs[None], sub_counts)
            row["iqm"] = float(point["iqm"][0])
            row["optimality_gap"] = float(point["optimality_gap"][0])
            boot[subset] = run_metrics(resampled[:, np.isin(game_of_run, present)], sub_counts)
            for name in RUN_METRICS:
                row[f"{name}_ci"] = percentile_ci(boot[subset][name], confidence)
        out[subset] = row
    mu_ao, mu_ho = out["agent_optimal"]["mean"], out["human_optimal"]["mean"]
    out["sym_hns"] = _number(metrics.sym_hns(mu_ao, mu_ho))
    out["asymmetry"] = _number(metrics.asymmetry(mu_ao, mu_ho))
    out["sym_hns_ci"] = out["asymmetry_ci"] = None
    if boot:
        ao, ho = boot["agent_optimal"]["mean"], boot["human_optimal"]["mean"]
        out["sym_hns_ci"] = percentile_ci(metrics.sym_hns(ao, ho), confidence)
        out["asymmetry_ci"] = percentile_ci(metrics.asymmetry(ao, ho), confidence)
    return out


def summarize_all(methods: list[MethodScores], split: Split, **kwargs: Any) -> dict[str, Any]:
    """The `--json` document: {"methods": {name: summarize(...)}}."""
    return {"methods": {m.name: summarize(m, split, **kwargs) for m in methods}}
