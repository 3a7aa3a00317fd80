"""The paper's task-feature analysis: mean HNS on high vs low action-space and Shooter vs other games."""

from __future__ import annotations

from jedi.games import games
from jedi.scoring.scores import MethodScores

HIGH_ACTIONS = 18  # games with the full 18-action set count as "high action space" (13 of the 26)


def feature_groups(high_actions: int = HIGH_ACTIONS) -> dict[str, list[str]]:
    """Games of each feature group, in the paper's task order."""
    table = games().values()
    return {
        f"actions >= {high_actions}": [g.name for g in table if g.num_actions >= high_actions],
        f"actions < {high_actions}": [g.name for g in table if g.num_actions < high_actions],
        "shooter": [g.name for g in table if g.shooter],
        "non-shooter": [g.name for g in table if not g.shooter],
    }


def feature_means(methods: list[MethodScores], high_actions: int = HIGH_ACTIONS) -> dict[str, dict[str, float | None]]:
    """{method: {group: mean per-game HNS over the group's scored games (None if none is scored)}}."""
    out: dict[str, dict[str, float | None]] = {}
    for m in methods:
        row: dict[str, float | None] = {}
        for group, names in feature_groups(high_actions).items():
            values = [m.game_means[g] for g in names if g in m.game_means]
            row[group] = sum(values) / len(values) if values else None
        out[m.name] = row
    return out
