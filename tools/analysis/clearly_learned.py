"""The per-run table of the CPU Atari setting (docs/atari_cpu.md): each run's mean return, its interval, HNS and the
learning rule's verdict (`jedi.scoring.learned`) against the random policy and the best constant action.

    python -m tools.analysis.clearly_learned runs/atari_cpu                        # every run below it: the table
    python -m tools.analysis.clearly_learned runs/atari_cpu --references reference_policies.json --json

The references are the returns of tools/analysis/reference_policies.py's `--out` file (default
`reference_policies.json`); a game it lacks is measured first (100 test episodes of each reference, on the seeds
the final evaluation uses) and added to the file.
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
from jedi.run.scores import write_json_atomic
from jedi.scoring.hns import hns
from jedi.scoring.learned import REFERENCES, learned, mean_ci
from tools.analysis.reference_policies import mean_cell, measure_game, merged

SCREEN_EPISODES, NUM_ENVS = 20, 8
SCORE_KEYS = ("method", "game", "seed", "env_steps", "episode_returns")  # what the tables read of a scores.json


def run_row(scores: dict[str, Any], references: dict[str, Any]) -> dict[str, Any]:
    """One run's line: mean return, its interval, HNS, the rule against each reference, wall time, env steps."""
    game, returns = canonical_game(scores["game"]), scores["episode_returns"]
    refs = references[game]
    rule = learned(game, returns, {name: refs[name]["returns"] for name in REFERENCES})
    row = {"method": scores["method"], "game": game, "seed": scores["seed"], "env_steps": scores["env_steps"],
           "episodes": len(returns), "mean_return": float(np.mean(returns)), "mean_ci": mean_ci(returns),
           "hns": hns(game, float(np.mean(returns))), "best_constant": refs["best_constant"]["policy"],
           "reference_means": {name: refs[name]["mean_return"] for name in REFERENCES}, **rule}
    if "train_s" in scores:
        row["wall_s"] = scores["train_s"] + scores.get("evaluation_s", 0.0)
    return row


def find_scores(roots: Sequence[Path]) -> list[dict[str, Any]]:
    """Every scores.json under the roots, in path order; a ValueError for a missing root, for no scores.json at all
    and naming a file that is not a run's scores."""
    missing = [str(r) for r in roots if not r.exists()]
    if missing:
        raise ValueError(f"no such file or directory: {missing[0]}")
    paths = sorted(p for root in roots for p in ([root] if root.is_file() else root.rglob("scores.json")))
    runs = []
    for path in paths:
        try:
            scores = json.loads(path.read_text())
        except (json.JSONDecodeError, UnicodeDecodeError) as err:
            raise ValueError(f"{path}: not JSON ({err})") from None
        lacking = [k for k in SCORE_KEYS if not isinstance(scores, dict) or k not in scores]
        if lacking:
            raise ValueError(f"{path}: not a run's scores (no {lacking[0]!r})")
        runs.append(scores)
    if not runs:
        raise ValueError(f"no scores.json under {', '.join(map(str, roots))}")
    return runs


def load_references(path: Path, games: Sequence[str], episodes: int) -> dict[str, Any]:
    """The references of `games` from `path`, those it lacks measured over `episodes` test episodes and added to it."""
    references = json.loads(path.read_text()) if path.exists() else {}
    missing = [g for g in dict.fromkeys(games) if g not in references]
    for game in missing:
        print(f"clearly_learned: measuring the reference policies of {game} into {path}", file=sys.stderr, flush=True)
        result = {game: measure_game(game, episodes, SCREEN_EPISODES, NUM_ENVS)}
        write_json_atomic(path, merged(path, result))
        references |= result
    return references


def table(rows: list[dict[str, Any]]) -> str:
    """The rows as a Markdown table: the lower bounds are the 2.5% quantiles of mean(run) - mean(reference)."""
    lines = ["| method | game | seed | env steps | mean return [95% CI] | HNS | lower bound vs random (mean) "
             "| lower bound vs best constant (mean) | margin | learned | wall |", "|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        wall = f"{r['wall_s'] / 60:.0f} min" if "wall_s" in r else "-"
        bounds, means = r["lower_bounds"], r["reference_means"]
        lines.append(f"| {r['method']} | {r['game']} | {r['seed']} | {r['env_steps']:,} | {mean_cell(r)} | {r['hns']:.3f} "
                     f"| {bounds['random']:.1f} ({means['random']:.1f}) "
                     f"| {bounds['best_constant']:.1f} ({r['best_constant']}: {means['best_constant']:.1f}) "
                     f"| {r['margin']:.2f} | {'yes' if r['learned'] else 'no'} | {wall} |")
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    """Print the table of the runs under the given directories."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("roots", nargs="+", type=Path, help="run directories (searched for scores.json) or scores.json files")
    p.add_argument("--references", type=Path, default=Path("reference_policies.json"),
                   help="reference_policies.py's --out file (games it lacks are measured and added)")
    p.add_argument("--json", action="store_true", help="print one JSON object instead of the table")
    a = p.parse_args(argv)
    try:
        runs = find_scores(a.roots)
    except ValueError as err:
        print(f"clearly_learned: error: {err}", file=sys.stderr)
        return 2
    try:
        references = load_references(a.references, [canonical_game(s["game"]) for s in runs],
                                     max(len(s["episode_returns"]) for s in runs))
    except (json.JSONDecodeError, OSError) as err:
        print(f"clearly_learned: error: cannot read the references {a.references}: {err}", file=sys.stderr)
        return 2
    rows = [run_row(s, references) for s in runs]
    print(json.dumps({"runs": rows}, indent=1) if a.json else table(rows))
    return 0


if __name__ == "__main__":
    sys.exit(main())
