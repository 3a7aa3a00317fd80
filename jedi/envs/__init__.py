"""Environments: the Atari100k protocol (docs/environments.md), bsuite's Catch, one factory, batched evaluation."""

from jedi.envs.atari import make_atari_env
from jedi.envs.catch import CATCH_ID, CatchEnv
from jedi.envs.evaluate import EpisodeResult, evaluate, run_episodes
from jedi.envs.factory import make_env
from jedi.envs.games import ATARI100K, CATCH, ale_id, resolve_game, valid_game_names

__all__ = [
    "ATARI100K",
    "CATCH",
    "CATCH_ID",
    "CatchEnv",
    "EpisodeResult",
    "ale_id",
    "evaluate",
    "make_atari_env",
    "make_env",
    "resolve_game",
    "run_episodes",
    "valid_game_names",
]
