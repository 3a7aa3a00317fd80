"""`make_env`: the single entry point from a game name to an environment (Catch or an Atari100k game)."""

from __future__ import annotations

from typing import Any

import gymnasium

from jedi.envs.atari import make_atari_env
from jedi.envs.catch import CATCH_ID
from jedi.envs.wrappers import SeedFirstReset
from jedi.games import CATCH, resolve_game


def make_env(game: str, *, train: bool = True, seed: int | None = None, **kwargs: Any) -> gymnasium.Env:
    """The env for `game` (case-insensitive): Catch (`kwargs` go to `gymnasium.make`), else `make_atari_env`."""
    name = resolve_game(game)
    if name == CATCH:
        return SeedFirstReset(gymnasium.make(CATCH_ID, **kwargs), seed)
    return make_atari_env(name, train=train, seed=seed, **kwargs)
