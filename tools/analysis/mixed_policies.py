"""What a policy spread over a few actions earns: uniformly random over a named subset of a game's actions (with
probability p; otherwise uniformly random over all of them), on the final evaluation's test episodes.

    python -m tools.analysis.mixed_policies RoadRunner --subsets UPLEFT UPLEFT,DOWNLEFT LEFT,UPLEFT,DOWNLEFT --p 1 0.9
    python -m tools.analysis.mixed_policies Boxing --subsets UPFIRE,DOWNFIRE --episodes 20 --json

Each (subset, p) is one policy; its entropy is printed in nats and as a fraction of log(num_actions), the scale of
`model.actor_critic.entropy_floor`. Episode k is reset with seed `--test-seed` + k, as the final evaluation and
`tools/analysis/reference_policies.py` reset theirs, so the means compare with the references' on the same episodes.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Sequence
from typing import Any

import numpy as np

from jedi.envs import make_env
from jedi.envs.episodes import evaluate
from jedi.games import resolve_game
from tools.analysis.reference_policies import mean_cell, summary


class MixedPolicy:
    """With probability p an action uniformly random over `subset`, otherwise one uniformly random over all."""

    def __init__(self, subset: Sequence[int], num_actions: int, p: float, seed: int = 0) -> None:
        self.subset = np.asarray(subset, dtype=np.int64)
        self.num_actions = num_actions
        self.p = p
        self.rng = np.random.default_rng(seed)

    def act(self, obs: np.ndarray, first: np.ndarray) -> np.ndarray:
        """One action per environment."""
        n = len(obs)
        inside = self.rng.choice(self.subset, size=n)  # (n_envs,)
        anywhere = self.rng.integers(0, self.num_actions, size=n, dtype=np.int64)  # (n_envs,)
        return np.where(self.rng.random(n) < self.p, inside, anywhere)


def mixed_entropy(subset_size: int, num_actions: int, p: float) -> float:
    """The entropy (nats) of p x uniform over `subset_size` actions + (1 - p) x uniform over all `num_actions`."""
    q = np.full(num_actions, (1.0 - p) / num_actions)
    q[:subset_size] += p / subset_size
    q = q[q > 0]
    return float(-(q * np.log(q)).sum())


def action_indices(names: Sequence[str], subset: str) -> list[int]:
    """The indices of a comma-separated list of action names (ValueError naming the game's actions if one is not)."""
    wanted = [name.strip().upper() for name in subset.split(",") if name.strip()]
    unknown = [name for name in wanted if name not in names]
    if unknown or not wanted:
        raise ValueError(f"unknown actions {unknown or subset!r}; this game's are {', '.join(names)}")
    return sorted({names.index(name) for name in wanted})


def measure(game: str, subsets: Sequence[str], ps: Sequence[float], episodes: int, num_envs: int,
            test_seed: int = 0) -> list[dict[str, Any]]:
    """One row per (subset, p): its returns (as `reference_policies.summary`), entropy and fraction of log A."""
    env = make_env(game, train=False)
    names = env.unwrapped.get_action_meanings()
    env.close()
    rows = []
    for subset in subsets:
        indices = action_indices(names, subset)
        for p in ps:
            returns = evaluate(MixedPolicy(indices, len(names), p, seed=test_seed), game, episodes=episodes,
                               num_envs=num_envs, seed=test_seed)
            entropy = mixed_entropy(len(indices), len(names), p)
            label = f"{p:g} x uniform over {','.join(names[i] for i in indices)}" + (" + the rest over all" if p < 1 else "")
            rows.append(summary(game, label, returns, test_seed)
                        | {"p": p, "entropy": entropy, "entropy_fraction": entropy / math.log(len(names))})
            print(f"mixed_policies: {game} {label}: {rows[-1]['mean_return']:.1f}", file=sys.stderr, flush=True)
    return rows


def table(rows: Sequence[dict[str, Any]]) -> str:
    """The rows as a Markdown table."""
    lines = ["| game | policy | entropy (nats) | of log A | episodes | mean return [95% CI] |", "|---|---|---|---|---|---|"]
    lines += [f"| {r['game']} | {r['policy']} | {r['entropy']:.2f} | {r['entropy_fraction']:.2f} | {r['episodes']} | "
              f"{mean_cell(r)} |" for r in rows]
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    """Measure the mixed policies of one game."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("game")
    p.add_argument("--subsets", nargs="+", required=True, help="comma-separated action names, one subset each")
    p.add_argument("--p", nargs="+", type=float, default=[1.0], help="probabilities of acting within the subset")
    p.add_argument("--episodes", type=int, default=100, help="test episodes of each policy")
    p.add_argument("--num-envs", type=int, default=10, help="environments run side by side")
    p.add_argument("--test-seed", type=int, default=0, help="episode k is reset with this seed + k (evaluation.seed)")
    p.add_argument("--json", action="store_true", help="print the rows as JSON instead of the table")
    a = p.parse_args(argv)
    try:
        if a.episodes < 1 or any(not 0.0 <= x <= 1.0 for x in a.p):
            raise ValueError("--episodes must be >= 1 and every --p within [0, 1]")
        rows = measure(resolve_game(a.game), a.subsets, a.p, a.episodes, a.num_envs, a.test_seed)
    except (KeyError, ValueError) as err:
        print(f"mixed_policies: error: {err}", file=sys.stderr)
        return 2
    print(json.dumps(rows, indent=1) if a.json else table(rows))
    return 0


if __name__ == "__main__":
    sys.exit(main())
