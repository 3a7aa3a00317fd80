"""Two methods on the same games and seeds (docs/atari_cpu.md "The pixel baseline"): per game and seed, each run's env
steps and mean return, and the 95% bootstrap interval of the difference of their means (10,000 resamples, the two
runs' test episodes resampled independently, as the learning rule does).

    python -m tools.analysis.compare_methods runs/                                   # JEDI against PixelDiffusion
    python -m tools.analysis.compare_methods runs/ --method JEDI --baseline PixelDiffusion --json
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from jedi.games import canonical_game
from jedi.scoring.learned import difference_interval, mean_ci
from tools.analysis.clearly_learned import find_scores
from tools.analysis.reference_policies import mean_cell


def pairs(runs: list[dict[str, Any]], method: str, baseline: str) -> list[tuple[dict[str, Any], dict[str, Any]]]:
    """(method's run, baseline's run) of every game and seed both have; a ValueError if one has two runs there."""
    by_key: dict[tuple[str, str, int], dict[str, Any]] = {}
    for s in runs:
        key = (s["method"], canonical_game(s["game"]), int(s["seed"]))
        if key in by_key:
            raise ValueError(f"two runs of {key[0]} on {key[1]}, seed {key[2]}: give one directory per run")
        by_key[key] = s
    return [(s, by_key[(baseline, game, seed)]) for (m, game, seed), s in sorted(by_key.items(), key=lambda kv: kv[0][1:])
            if m == method and (baseline, game, seed) in by_key]


def side(scores: dict[str, Any]) -> dict[str, Any]:
    """One run of a pair: its method, env steps, mean return and the mean's 95% interval."""
    x = scores["episode_returns"]
    return {"method": scores["method"], "env_steps": scores["env_steps"], "mean_return": float(np.mean(x)),
            "mean_ci": mean_ci(x)}


def pair_row(run: dict[str, Any], base: dict[str, Any]) -> dict[str, Any]:
    """One game and seed: both runs and the 95% interval of the difference of their mean returns."""
    x, y = run["episode_returns"], base["episode_returns"]
    return {"game": canonical_game(run["game"]), "seed": int(run["seed"]), "run": side(run), "baseline": side(base),
            "difference": float(np.mean(x) - np.mean(y)), "difference_ci": difference_interval(x, y)}


def table(rows: list[dict[str, Any]]) -> str:
    """The rows as a Markdown table."""
    lines = ["| game | seed | method: env steps, mean return [95% CI] | baseline: env steps, mean return [95% CI] "
             "| difference of means [95% CI] | above |", "|---|---|---|---|---|---|"]
    for r in rows:
        low, high = r["difference_ci"]
        cells = [f"{s['method']}: {s['env_steps']:,}, {mean_cell(s)}" for s in (r["run"], r["baseline"])]
        lines.append(f"| {r['game']} | {r['seed']} | {' | '.join(cells)} | {r['difference']:.1f} [{low:.1f}, {high:.1f}] "
                     f"| {'yes' if low > 0 else 'no'} |")
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    """Print the comparison of the runs under the given directories."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("roots", nargs="+", type=Path, help="run directories (searched for scores.json) or scores.json files")
    p.add_argument("--method", default="JEDI", help="the method compared (scores.json's `method`; default JEDI)")
    p.add_argument("--baseline", default="PixelDiffusion", help="the method it is compared with (default PixelDiffusion)")
    p.add_argument("--json", action="store_true", help="print one JSON object instead of the table")
    a = p.parse_args(argv)
    try:
        rows = [pair_row(run, base) for run, base in pairs(find_scores(a.roots), a.method, a.baseline)]
    except ValueError as err:
        print(f"compare_methods: error: {err}", file=sys.stderr)
        return 2
    if not rows:
        print(f"compare_methods: error: no game and seed with runs of both {a.method} and {a.baseline}", file=sys.stderr)
        return 2
    print(json.dumps({"pairs": rows}, indent=1) if a.json else table(rows))
    return 0


if __name__ == "__main__":
    sys.exit(main())
