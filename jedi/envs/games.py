"""The games the env factory knows: the 26 Atari100k games (from the scoring tables) and Catch."""

from __future__ import annotations

from collections.abc import Mapping
from types import MappingProxyType

from jedi.scoring.games import Game, UnknownGameError, canonical_game, closest_name, games

CATCH = "Catch"

# The 26 Atari100k games by canonical name (action count, Shooter flag, paper subset, reference scores), read-only.
ATARI100K: Mapping[str, Game] = MappingProxyType(games())


def valid_game_names() -> list[str]:
    """Every name `make_env` accepts: Catch, then the 26 Atari100k games in the paper's order."""
    return [CATCH, *ATARI100K]


def resolve_game(name: str) -> str:
    """The canonical name of a game (`"catch"` -> `"Catch"`, `"ALE/ms_pacman-v5"` -> `"MsPacman"`)."""
    if name.strip().lower() == CATCH.lower():
        return CATCH
    try:
        return canonical_game(name)
    except UnknownGameError:
        valid = valid_game_names()
        close = closest_name(name, valid)
        hint = f"did you mean {close!r}? " if close else ""
        raise UnknownGameError(f"unknown game {name!r}; {hint}valid names: {', '.join(valid)}") from None


def ale_id(game: str) -> str:
    """The gymnasium id of an Atari100k game's ALE v5 environment (`"Pong"` -> `"ALE/Pong-v5"`)."""
    name = resolve_game(game)
    if name == CATCH:
        raise UnknownGameError(f"{game!r} is not an Atari100k game; make_env(\"Catch\") makes Catch")
    return f"ALE/{name}-v5"


def num_actions(game: str) -> int:
    """Size of the game's (minimal) action set: 3 for Catch, the Atari100k table's count otherwise."""
    name = resolve_game(game)
    return 3 if name == CATCH else ATARI100K[name].num_actions
