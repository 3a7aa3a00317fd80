"""The bars a learned policy must clear: the random policy and the best constant action of each game, on test episodes.

    python -m tools.analysis.reference_policies --games RoadRunner,KungFuMaster,Boxing          # 100 episodes each
    python -m tools.analysis.reference_policies --games Pong --episodes 100 --screen 20 --json

Per game: the uniformly random policy over `--episodes` test episodes (seeds 0..N-1, the final evaluation's); every
constant action over `--screen` episodes (seeds 10000..), and the best of them (by mean return) again over
`--episodes` fresh episodes (seeds 20000..), so its reported figures are not the maximum of noisy screens. For
the development games of `jedi.scoring.learned` it also counts the episodes that reach the game's threshold.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from typing import Any

import numpy as np

from jedi.envs import make_env
from jedi.envs.episodes import evaluate
from jedi.envs.policy import RandomPolicy
from jedi.games import canonical_game
from jedi.scoring.learned import THRESHOLDS, episodes_at_threshold, mean_ci
from tools.analysis.clearly_learned import mean_cell

SCREEN_SEED, BEST_SEED = 10_000, 20_000


class ConstantPolicy:
    """The same action in every env at every step."""

    def __init__(self, action: int) -> None:
        self.action = action

    def act(self, obs: np.ndarray, first: np.ndarray) -> np.ndarray:
        """`action` for each env."""
        return np.full(len(obs), self.action, dtype=np.int64)  # (n_envs,)


def summary(game: str, policy: str, returns: list[float]) -> dict[str, Any]:
    """Mean return, its 95% interval, and the episodes at the game's threshold (development games only)."""
    out = {"game": game, "policy": policy, "episodes": len(returns), "mean_return": float(np.mean(returns)),
           "mean_ci": mean_ci(returns)}
    if game in THRESHOLDS:
        out |= {"threshold": THRESHOLDS[game], "at_threshold": episodes_at_threshold(game, returns)}
    return out


def measure_game(game: str, episodes: int, screen: int, num_envs: int) -> dict[str, Any]:
    """The random policy, the constant actions' screen and the best constant action of one game."""
    env = make_env(game, train=False)
    meanings = env.unwrapped.get_action_meanings()
    env.close()
    random = evaluate(RandomPolicy(len(meanings), seed=0), game, episodes=episodes, num_envs=num_envs, seed=0)
    screens = {}
    for action, name in enumerate(meanings):
        screens[name] = float(np.mean(evaluate(ConstantPolicy(action), game, episodes=screen, num_envs=num_envs,
                                               seed=SCREEN_SEED)))
        print(f"reference_policies: {game} {name}: {screens[name]:.1f} over {screen} episodes", file=sys.stderr, flush=True)
    best = max(screens, key=screens.get)
    best_returns = evaluate(ConstantPolicy(meanings.index(best)), game, episodes=episodes, num_envs=num_envs, seed=BEST_SEED)
    return {"random": summary(game, "random", random), "best_constant": summary(game, f"constant {best}", best_returns),
            "constant_screen": screens}


def table(results: dict[str, dict[str, Any]]) -> str:
    """The random policy and the best constant action per game, as a Markdown table."""
    lines = ["| game | policy | episodes | mean return [95% CI] | episodes >= threshold |", "|---|---|---|---|---|"]
    for result in results.values():
        for row in (result["random"], result["best_constant"]):
            at = f"{row['at_threshold']} (>= {row['threshold']:g})" if "threshold" in row else "-"
            lines.append(f"| {row['game']} | {row['policy']} | {row['episodes']} | {mean_cell(row)} | {at} |")
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    """Measure the reference policies of the named games."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--games", default=",".join(THRESHOLDS), help="comma-separated games (default: the development games)")
    p.add_argument("--episodes", type=int, default=100, help="test episodes of the random and the best constant policy")
    p.add_argument("--screen", type=int, default=20, help="test episodes of each constant action's screen")
    p.add_argument("--num-envs", type=int, default=8, help="environments run side by side")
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
    results = {g: measure_game(g, a.episodes, a.screen, a.num_envs) for g in games}
    print(json.dumps(results, indent=1) if a.json else table(results))
    return 0


if __name__ == "__main__":
    sys.exit(main())
