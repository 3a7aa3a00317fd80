"""The Agent-Optimal / Human-Optimal split, derived by the paper's rule (docs/scoring.md)."""

from __future__ import annotations

from dataclasses import dataclass

from jedi.games import games, read_data_csv
from jedi.scoring.hns import hns

SUBSETS = ("all", "agent_optimal", "human_optimal")
DEFAULT_THRESHOLD = 0.75


@dataclass(frozen=True)
class Split:
    """Games of each subset, each tuple in the paper's task order."""

    agent_optimal: tuple[str, ...]
    human_optimal: tuple[str, ...]
    threshold: float

    def games_of(self, subset: str) -> tuple[str, ...]:
        """The games of `all`, `agent_optimal` or `human_optimal`."""
        if subset == "all":
            return tuple(g for g in games() if g in self.agent_optimal or g in self.human_optimal)
        if subset not in SUBSETS:
            raise ValueError(f"unknown subset {subset!r}; expected one of {', '.join(SUBSETS)}")
        return getattr(self, subset)


def average_agent_scores() -> dict[str, float]:
    """Per-game mean raw score of IRIS, TWM, DreamerV3 and STORM (the paper's 'average agent')."""
    return {r["game"]: float(r["score"]) for r in read_data_csv("atari100k_average_agent_scores.csv")}


def derive_split(threshold: float = DEFAULT_THRESHOLD, reference: dict[str, float] | None = None) -> Split:
    """Agent-Optimal = games whose reference-agent HNS is > threshold; the rest are Human-Optimal."""
    reference = average_agent_scores() if reference is None else reference
    ao = tuple(g for g in games() if hns(g, reference[g]) > threshold)
    ho = tuple(g for g in games() if g not in ao)
    return Split(agent_optimal=ao, human_optimal=ho, threshold=threshold)
