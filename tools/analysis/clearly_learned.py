"""The per-run table of the CPU Atari setting (docs/atari_cpu.md): each run's mean return, its interval, HNS and
whether it clearly learned its game (the rule is `jedi.scoring.learned`).

    python -m tools.analysis.clearly_learned runs/atari_cpu            # every run below it: the table
    python -m tools.analysis.clearly_learned runs/atari_cpu --json     # the same as one JSON object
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
from jedi.scoring.hns import hns
from jedi.scoring.learned import THRESHOLDS, clearly_learned, episodes_at_threshold, mean_ci


def run_row(scores: dict[str, Any]) -> dict[str, Any]:
    """One run's line: mean return, its interval, HNS, episodes at the threshold, the verdict, wall time, env steps."""
    game, returns = scores["game"], scores["episode_returns"]
    row = {"method": scores["method"], "game": game, "seed": scores["seed"], "env_steps": scores["env_steps"],
           "episodes": len(returns), "mean_return": float(np.mean(returns)), "mean_ci": mean_ci(returns),
           "hns": hns(game, float(np.mean(returns)))}
    if canonical_game(game) in THRESHOLDS:
        row |= {"threshold": THRESHOLDS[canonical_game(game)], "at_threshold": episodes_at_threshold(game, returns),
                "clearly_learned": clearly_learned(game, returns)}
    if "train_s" in scores:
        row["wall_s"] = scores["train_s"] + scores.get("evaluation_s", 0.0)
    return row


def find_scores(roots: Sequence[Path]) -> list[dict[str, Any]]:
    """Every scores.json under the roots, in path order."""
    paths = sorted(p for root in roots for p in ([root] if root.is_file() else root.rglob("scores.json")))
    return [json.loads(p.read_text()) for p in paths]


def mean_cell(row: dict[str, Any]) -> str:
    """A row's mean return and its 95% interval, as a table cell."""
    low, high = row["mean_ci"]
    return f"{row['mean_return']:.1f} [{low:.1f}, {high:.1f}]"


def table(rows: list[dict[str, Any]]) -> str:
    """The rows as a Markdown table."""
    lines = ["| method | game | seed | env steps | mean return [95% CI] | HNS | episodes >= threshold | clearly learned | wall |",
             "|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        wall = f"{r['wall_s'] / 60:.0f} min" if "wall_s" in r else "-"
        verdict = ("yes" if r["clearly_learned"] else "no") if "clearly_learned" in r else "-"
        at = f"{r['at_threshold']} / {r['episodes']} (>= {r['threshold']:g})" if "threshold" in r else "-"
        lines.append(f"| {r['method']} | {r['game']} | {r['seed']} | {r['env_steps']:,} | {mean_cell(r)} "
                     f"| {r['hns']:.3f} | {at} | {verdict} | {wall} |")
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    """Print the table of the runs under the given directories."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("roots", nargs="+", type=Path, help="run directories (searched for scores.json) or scores.json files")
    p.add_argument("--json", action="store_true", help="print one JSON object instead of the table")
    a = p.parse_args(argv)
    missing = [str(r) for r in a.roots if not r.exists()]
    if missing:
        print(f"clearly_learned: error: no such file or directory: {missing[0]}", file=sys.stderr)
        return 2
    rows = [run_row(s) for s in find_scores(a.roots)]
    if not rows:
        print(f"clearly_learned: error: no scores.json under {', '.join(map(str, a.roots))}", file=sys.stderr)
        return 2
    print(json.dumps({"runs": rows}, indent=1) if a.json else table(rows))
    return 0


if __name__ == "__main__":
    sys.exit(main())
