"""Environments: the Atari100k protocol (docs/environments.md), bsuite's Catch, one factory, batched test episodes."""

from jedi.envs.atari import ale_id, make_atari_env
from jedi.envs.catch import CATCH_ID, CatchEnv
from jedi.envs.episodes import EpisodeResult, evaluate, run_episodes
from jedi.envs.factory import make_env

__all__ = [
    "CATCH_ID",
    "CatchEnv",
    "EpisodeResult",
    "ale_id",
    "evaluate",
    "make_atari_env",
    "make_env",
    "run_episodes",
]
