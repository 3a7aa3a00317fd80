"""The 26 Atari100k games: reference scores, task metadata, name lookup and HNS."""

from __future__ import annotations

import csv
import difflib
import re
from dataclasses import dataclass
from functools import cache
from importlib import resources

import numpy as np

_DATA = resources.files("jedi.scoring") / "data"


class UnknownGameError(ValueError):
    """A game name that is not one of the 26 Atari100k games."""


@dataclass(frozen=True)
class Game:
    """One Atari100k game: reference scores and the task features the paper analyses."""

    name: str
    random: float
    human: float
    num_actions: int
    shooter: bool
    paper_subset: str  # "AO" or "HO", as printed in the paper's table


def read_data_csv(filename: str) -> list[dict[str, str]]:
    """Rows of one of the package's data CSVs (the paper's tables)."""
    with (_DATA / filename).open(newline="") as f:
        return list(csv.DictReader(f))


@cache
def games() -> dict[str, Game]:
    """All 26 games by canonical name, in the paper's task order."""
    reference = {r["game"]: r for r in read_data_csv("atari100k_reference_scores.csv")}
    table = {}
    for row in read_data_csv("atari100k_tasks.csv"):
        ref = reference[row["game"]]
        table[row["game"]] = Game(
            name=row["game"],
            random=float(ref["random"]),
            human=float(ref["human"]),
            num_actions=int(row["num_actions"]),
            shooter=row["shooter"] == "1",
            paper_subset=row["paper_subset"],
        )
    return table


def _key(name: str) -> str:
    """Lookup key: lower case, no version suffix, no `ALE/` prefix, no punctuation."""
    name = re.sub(r"^ALE/|NoFrameskip|Deterministic|-v\d+$", "", name.strip(), flags=re.I)
    return re.sub(r"[^a-z0-9]", "", name.lower())


@cache
def _by_key() -> dict[str, str]:
    return {_key(name): name for name in games()}


def closest_name(name: str, candidates: list[str]) -> str | None:
    """The candidate that `name` most likely misspells (compared without case or punctuation), if any is close."""
    by_key = {_key(c): c for c in candidates}
    close = difflib.get_close_matches(_key(name), by_key, n=1, cutoff=0.6)
    return by_key[close[0]] if close else None


def canonical_game(name: str) -> str:
    """The canonical name of a game given as `MsPacman`, `ms_pacman`, `ALE/MsPacman-v5`, ..."""
    found = _by_key().get(_key(name))
    if found is None:
        close = closest_name(name, list(games()))
        hint = f"did you mean {close!r}?" if close else "valid names: " + ", ".join(games())
        raise UnknownGameError(f"unknown Atari100k game {name!r}; {hint}")
    return found


def hns(game: str, score: float | np.ndarray) -> float | np.ndarray:
    """Human-normalized score: (score - random) / (human - random)."""
    g = games()[canonical_game(game)]
    normalized = (np.asarray(score, dtype=float) - g.random) / (g.human - g.random)
    return float(normalized) if normalized.ndim == 0 else normalized
