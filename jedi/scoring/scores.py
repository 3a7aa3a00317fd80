"""One method's human-normalized scores: the runs of each game and the per-game means."""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field

import numpy as np

from jedi.games import canonical_game, games
from jedi.scoring.hns import hns


@dataclass(frozen=True)
class MethodScores:
    """HNS of one method. `runs` may be empty when only per-game means are published (SimPLE)."""

    name: str
    game_means: dict[str, float]
    runs: dict[str, np.ndarray] = field(default_factory=dict)  # game -> (n_runs,) HNS

    @property
    def has_runs(self) -> bool:
        """Whether run-level scores exist for every scored game (needed for IQM, gap and CIs)."""
        return bool(self.runs) and set(self.runs) == set(self.game_means)

    @property
    def n_runs(self) -> int:
        """Total number of runs over all games."""
        return sum(len(r) for r in self.runs.values())

    def flat_runs(self, games_: Iterable[str]) -> tuple[np.ndarray, np.ndarray]:
        """Runs of the given games stored game after game, and each game's run count."""
        chosen = [self.runs[g] for g in games_]
        values = np.concatenate(chosen) if chosen else np.zeros(0)  # (n_runs_total,)
        return values, np.array([len(r) for r in chosen], dtype=int)  # (n_games,)

    @classmethod
    def from_runs(cls, name: str, runs: Mapping[str, Iterable[float]], *, raw: bool = True) -> MethodScores:
        """Scores from runs per game: raw game scores (`raw=True`) or HNS already."""
        table: dict[str, np.ndarray] = {}
        for game, values in runs.items():
            game = canonical_game(game)
            x = np.asarray(list(values), dtype=float)  # (n_runs,)
            if x.ndim != 1 or x.size == 0:
                raise ValueError(f"{name}: game {game} has no runs")
            if not np.all(np.isfinite(x)):
                raise ValueError(f"{name}: game {game} has a non-finite score")
            x = hns(game, x) if raw else x
            table[game] = np.concatenate([table[game], x]) if game in table else x
        ordered = {g: table[g] for g in games() if g in table}
        return cls(name=name, game_means={g: float(x.mean()) for g, x in ordered.items()}, runs=ordered)

    @classmethod
    def from_means(cls, name: str, means: Mapping[str, float], *, raw: bool = True) -> MethodScores:
        """Scores from per-game means only: raw game scores (`raw=True`) or HNS already."""
        table = {canonical_game(g): float(hns(g, s) if raw else s) for g, s in means.items()}
        return cls(name=name, game_means={g: table[g] for g in games() if g in table})

    def with_runs(self, runs: Mapping[str, np.ndarray]) -> MethodScores:
        """The same per-game means with run-level HNS attached (the published tables give both)."""
        ordered = {g: np.asarray(runs[g], dtype=float) for g in self.game_means if g in runs}
        return MethodScores(name=self.name, game_means=self.game_means, runs=ordered)
