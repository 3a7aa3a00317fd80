"""Benchmark of the scoring path: bootstrap aggregates (vectorised vs a per-resample loop) and `jedi report` start-up.

    python -m tools.bench.scoring_speed [--json] [--reps 2000]

Prints one JSON object with --json, else a readable table. Ratios are the stable numbers on a noisy machine.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import time

import numpy as np

from jedi.scoring.bootstrap import method_rng, stratified_resample
from jedi.scoring.io import load_baselines
from jedi.scoring.scores import MethodScores
from jedi.scoring.subsets import derive_split
from jedi.scoring.summary import run_metrics, summarize_all
from tools.bench._output import print_measurements


def best_of(fn, repeat: int = 3) -> float:
    """Fastest wall time of `repeat` calls, in seconds."""
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return min(times)


def loop_bootstrap(methods: list[MethodScores], reps: int) -> None:
    """The same statistics with one resample at a time (the naive way, for the ratio)."""
    for m in methods:
        runs, counts = m.flat_runs(list(m.game_means))
        rng = method_rng(0, m.name)
        for _ in range(reps):
            run_metrics(stratified_resample(runs, counts, 1, rng), counts)


def synthetic(n_methods: int, runs_per_game: int) -> list[MethodScores]:
    """Methods with `runs_per_game` random HNS runs on each of the 26 games."""
    rng = np.random.default_rng(0)
    names = list(derive_split().games_of("all"))
    return [MethodScores.from_runs(f"M{i}", {g: rng.gamma(2.0, 0.4, runs_per_game) for g in names}, raw=False)
            for i in range(n_methods)]


def startup_s(args: list[str]) -> float:
    """Wall time of a fresh `python -m jedi ...` process."""
    t = time.perf_counter()
    subprocess.run([sys.executable, "-m", "jedi", *args], check=True, capture_output=True)
    return time.perf_counter() - t


def main() -> None:
    """Run every variant and print the results."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--reps", type=int, default=2000)
    args = p.parse_args()
    split = derive_split()
    with_runs = [m for m in load_baselines() if m.has_runs]  # 6 methods x 130 runs
    big = synthetic(6, 100)  # 6 methods x 2600 runs
    results = {
        "baselines_6x130_vectorised_s": best_of(lambda: summarize_all(with_runs, split, reps=args.reps)),
        "baselines_6x130_loop_s": best_of(lambda: loop_bootstrap(with_runs, args.reps), repeat=1),
        "synthetic_6x2600_vectorised_s": best_of(lambda: summarize_all(big, split, reps=args.reps), repeat=1),
        "report_startup_help_s": best_of(lambda: startup_s(["report", "--help"])),
        "report_baselines_quiet_s": best_of(lambda: startup_s(["report", "--baselines", "--quiet"])),
    }
    results["loop_over_vectorised_ratio"] = results["baselines_6x130_loop_s"] / results["baselines_6x130_vectorised_s"]
    results["reps"] = args.reps
    print_measurements(results, args.json)


if __name__ == "__main__":
    main()
