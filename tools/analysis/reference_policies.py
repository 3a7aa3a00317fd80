"""The bars a learned policy must clear: the random policy and the best constant action of each game, on the final
evaluation's test episodes, every episode's return printed.

    python -m tools.analysis.reference_policies --games RoadRunner,KungFuMaster,Boxing --out reference_policies.json
    python -m tools.analysis.reference_policies --games Pong --episodes 100 --screen 20 --json

Per game: the uniformly random policy over `--episodes` test episodes, episode k reset with seed `--test-seed` + k
as the final evaluation resets its episodes (`evaluation.seed`, default 0); every constant action screened over
`--screen` episodes on other seeds (10000..), and the best of them (by mean return) measured on the same test
episodes as the random policy, so its figures are not the maximum of noisy screens. `--out` keeps the returns in a
JSON file (games already in it are replaced) that `tools/analysis/clearly_learned.py --references` reads.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from jedi.envs import make_env
from jedi.envs.episodes import evaluate
from jedi.envs.policy import RandomPolicy
from jedi.games import canonical_game
from jedi.run.scores import write_json_atomic
from jedi.scoring.learned import mean_ci

SCREEN_SEED = 10_000
DEVELOPMENT_GAMES = ("KungFuMaster", "Boxing", "RoadRunner")


class ConstantPolicy:
    """The same action in every env at every step."""

    def __init__(self, action: int) -> None:
        self.action = action

    def act(self, obs: np.ndarray, first: np.ndarray) -> np.ndarray:
        """`action` for each env."""
        return np.full(len(obs), self.action, dtype=np.int64)  # (n_envs,)


def mean_cell(row: dict[str, Any]) -> str:
    """A row's mean return and its 95% interval, as a table cell."""
    low, high = row["mean_ci"]
    return f"{row['mean_return']:.1f} [{low:.1f}, {high:.1f}]"


def summary(game: str, policy: str, returns: list[float], test_seed: int) -> dict[str, Any]:
    """A reference's episodes: their returns in order of k (seed `test_seed` + k), the mean and its 95% interval."""
    return {"game": game, "policy": policy, "episodes": len(returns), "test_seed": test_seed,
            "mean_return": float(np.mean(returns)), "mean_ci": mean_ci(returns), "returns": [float(r) for r in returns]}


def measure_game(game: str, episodes: int, screen: int, num_envs: int, test_seed: int = 0) -> dict[str, Any]:
    """The random policy, the constant actions' screen and the best constant action of one game."""
    env = make_env(game, train=False)
    meanings = env.unwrapped.get_action_meanings()
    env.close()
    random = evaluate(RandomPolicy(len(meanings), seed=test_seed), game, episodes=episodes, num_envs=num_envs,
                      seed=test_seed)
    screens = {}
    for action, name in enumerate(meanings):
        screens[name] = float(np.mean(evaluate(ConstantPolicy(action), game, episodes=screen, num_envs=num_envs,
                                               seed=SCREEN_SEED)))
        print(f"reference_policies: {game} {name}: {screens[name]:.1f} over {screen} episodes", file=sys.stderr, flush=True)
    best = max(screens, key=screens.get)
    best_returns = evaluate(ConstantPolicy(meanings.index(best)), game, episodes=episodes, num_envs=num_envs,
                            seed=test_seed)
    return {"random": summary(game, "random", random, test_seed),
            "best_constant": summary(game, f"constant {best}", best_returns, test_seed) | {"action": meanings.index(best)},
            "constant_screen": screens}


def table(results: dict[str, dict[str, Any]]) -> str:
    """The random policy and the best constant action per game as a Markdown table, then every episode's return."""
    lines = ["| game | policy | episodes | mean return [95% CI] |", "|---|---|---|---|"]
    for result in results.values():
        for row in (result["random"], result["best_constant"]):
            lines.append(f"| {row['game']} | {row['policy']} | {row['episodes']} | {mean_cell(row)} |")
    for result in results.values():
        for row in (result["random"], result["best_constant"]):
            returns = ", ".join(f"{r:g}" for r in row["returns"])
            lines += ["", f"{row['game']}, {row['policy']}, episodes k = 0..{row['episodes'] - 1} "
                          f"(seed {row['test_seed']} + k): {returns}"]
    return "\n".join(lines)


def merged(path: Path, results: dict[str, dict[str, Any]]) -> dict[str, Any]:
    """The references in `path` (if it exists) with `results`' games added or replaced."""
    old = json.loads(path.read_text()) if path.exists() else {}
    return {**old, **results}


def main(argv: Sequence[str] | None = None) -> int:
    """Measure the reference policies of the named games."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--games", default=",".join(DEVELOPMENT_GAMES), help="comma-separated games (default: the development games)")
    p.add_argument("--episodes", type=int, default=100, help="test episodes of the random and the best constant policy")
    p.add_argument("--screen", type=int, default=20, help="test episodes of each constant action's screen")
    p.add_argument("--num-envs", type=int, default=8, help="environments run side by side")
    p.add_argument("--test-seed", type=int, default=0, help="episode k is reset with this seed + k (evaluation.seed)")
    p.add_argument("--out", type=Path, help="write the returns to this JSON file (its other games kept)")
    p.add_argument("--json", action="store_true", help="print one JSON object instead of the table")
    a = p.parse_args(argv)
    try:
        games = [canonical_game(g) for g in a.games.split(",") if g.strip()]
    except (KeyError, ValueError) as err:
        print(f"reference_policies: error: {err}", file=sys.stderr)
        return 2
    if a.episodes < 1 or a.screen < 1:
        print("reference_policies: error: --episodes and --screen must be >= 1", file=sys.stderr)
        return 2
    results = {g: measure_game(g, a.episodes, a.screen, a.num_envs, a.test_seed) for g in games}
    if a.out:
        write_json_atomic(a.out, merged(a.out, results))
    print(json.dumps(results, indent=1) if a.json else table(results))
    return 0


if __name__ == "__main__":
    sys.exit(main())
