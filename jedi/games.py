"""The games jedi knows: the 26 Atari100k games (the paper's tables, with reference scores) and Catch; name lookup."""

from __future__ import annotations

import csv
import difflib
import re
from collections.abc import Mapping
from dataclasses import dataclass
from functools import cache
from importlib import resources
from types import MappingProxyType

_DATA = resources.files("jedi") / "data"
CATCH = "Catch"


class UnknownGameError(ValueError):
    """A game name that is not one of the 26 Atari100k games (nor Catch, where Catch is accepted)."""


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
    """Rows of one of the package's data CSVs (the paper's tables, in `jedi/data/`)."""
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


# The 26 Atari100k games by canonical name (action count, Shooter flag, paper subset, reference scores), read-only.
ATARI100K: Mapping[str, Game] = MappingProxyType(games())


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
    """The canonical name of an Atari100k game given as `MsPacman`, `ms_pacman`, `ALE/MsPacman-v5`, ..."""
    found = _by_key().get(_key(name))
    if found is None:
        close = closest_name(name, list(games()))
        hint = f"did you mean {close!r}?" if close else "valid names: " + ", ".join(games())
        raise UnknownGameError(f"unknown Atari100k game {name!r}; {hint}")
    return found


def valid_game_names() -> list[str]:
    """Every name `make_env` accepts: Catch, then the 26 Atari100k games in the paper's order."""
    return [CATCH, *ATARI100K]


def resolve_game(name: str) -> str:
    """The canonical name of any game, Catch included (`"catch"` -> `"Catch"`, `"ALE/ms_pacman-v5"` -> `"MsPacman"`)."""
    if name.strip().lower() == CATCH.lower():
        return CATCH
    try:
        return canonical_game(name)
    except UnknownGameError:
        valid = valid_game_names()
        close = closest_name(name, valid)
        hint = f"did you mean {close!r}? " if close else ""
        raise UnknownGameError(f"unknown game {name!r}; {hint}valid names: {', '.join(valid)}") from None


def num_actions(game: str) -> int:
    """Size of the game's (minimal) action set: 3 for Catch, the Atari100k table's count otherwise."""
    name = resolve_game(game)
    return 3 if name == CATCH else ATARI100K[name].num_actions
