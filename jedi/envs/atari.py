"""`make_atari_env`: one Atari100k game under the paper's protocol (docs/environments.md); `ale_id`, its ALE env id."""

from __future__ import annotations

import ale_py
import gymnasium

from jedi.envs.wrappers import FrameSkip, LifeLoss, MaxPoolFrameSkip, NoopReset, ResizeObservation, SeedFirstReset
from jedi.games import CATCH, UnknownGameError, resolve_game

gymnasium.register_envs(ale_py)


def ale_id(game: str) -> str:
    """The gymnasium id of an Atari100k game's ALE v5 environment (`"Pong"` -> `"ALE/Pong-v5"`)."""
    name = resolve_game(game)
    if name == CATCH:
        raise UnknownGameError(f"{game!r} is not an Atari100k game; make_env(\"Catch\") makes Catch")
    return f"ALE/{name}-v5"


def make_atari_env(
    game: str,
    *,
    train: bool = True,
    seed: int | None = None,
    frame_skip: FrameSkip = 4,
    size: int = 64,
    noop_max: int = 30,
    max_episode_frames: int = 108_000,
    reset_game_on_life_loss: bool = False,
) -> gymnasium.Env:
    """An Atari100k game: (size, size, 3) uint8 RGB, max-pooled frame skip, no-op starts, raw rewards.

    `train=True` ends an episode on a life loss (`info["life_loss"]`); the unseeded reset that follows continues the game
    from the next life, as DIAMOND's code does, unless `reset_game_on_life_loss=True` (docs/environments.md).
    Episodes are truncated after `max_episode_frames` ALE frames. `info` carries `lives`, `frames`, `life_loss` and,
    after a reset, `noops`.
    """
    env = gymnasium.make(
        ale_id(game),
        frameskip=1,
        repeat_action_probability=0.0,
        full_action_space=False,
        max_num_frames_per_episode=max_episode_frames,
    )
    env = NoopReset(env, noop_max)
    env = MaxPoolFrameSkip(env, frame_skip)
    env = ResizeObservation(env, size)
    env = LifeLoss(env, terminate=train, reset_game=reset_game_on_life_loss)
    return SeedFirstReset(env, seed)
