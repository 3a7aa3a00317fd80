"""Env snapshots: a fresh env restored from a snapshot continues exactly, through a weights-only checkpoint."""

import io

import numpy as np
import pytest
import torch

from jedi.envs import make_env
from jedi.envs.snapshot import env_state, restore_env_state
from jedi.games import ATARI100K


def roll(env, actions):
    """Observations, rewards and ends of stepping `actions`."""
    out = []
    for a in actions:
        obs, reward, terminated, truncated, info = env.step(int(a))
        out.append((obs.copy(), float(reward), terminated, truncated, info["lives"]))
        if terminated or truncated:
            env.reset()
    return out


@pytest.mark.parametrize("game, kwargs", [("Breakout", {}), ("Breakout", {"frame_skip": (2, 6)}), ("Catch", {})])
def test_restored_env_continues_exactly(game, kwargs):
    env = make_env(game, train=True, seed=11, **kwargs)
    env.reset()
    rng = np.random.default_rng(0)
    roll(env, rng.integers(0, env.action_space.n, 40))
    buffer = io.BytesIO()
    torch.save(env_state(env), buffer)  # as in a checkpoint ...
    buffer.seek(0)
    state = torch.load(buffer, weights_only=True)  # ... read back safely
    actions = rng.integers(0, env.action_space.n, 120)
    expected = roll(env, actions)
    fresh = make_env(game, train=True, seed=999, **kwargs)  # another seed: everything must come from the snapshot
    restore_env_state(fresh, state)
    got = roll(fresh, actions)
    assert len(got) == len(expected)
    for (o1, *r1), (o2, *r2) in zip(expected, got, strict=True):
        np.testing.assert_array_equal(o1, o2)
        assert r1 == r2


@pytest.mark.parametrize("game", list(ATARI100K))
def test_every_atari100k_game_restores_exactly(game):
    env = make_env(game, train=True, seed=11)
    env.reset()
    rng = np.random.default_rng(0)
    roll(env, rng.integers(0, env.action_space.n, 40))
    state = env_state(env)
    actions = rng.integers(0, env.action_space.n, 100)
    expected = roll(env, actions)
    fresh = make_env(game, train=True, seed=5)
    restore_env_state(fresh, state)
    for (o1, *r1), (o2, *r2) in zip(expected, roll(fresh, actions), strict=True):
        np.testing.assert_array_equal(o1, o2)
        assert r1 == r2
