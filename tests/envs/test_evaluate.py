"""Batched evaluation: exactly N episodes, deterministic, equal to running the episodes one at a time."""

from __future__ import annotations

import numpy as np
import pytest

from jedi.envs import evaluate, make_env, run_episodes
from jedi.envs.catch import BALL_RGB, ROWS


class PixelHashPolicy:
    """A deterministic policy that acts on each row alone: a hash of the observation's pixels."""

    def __init__(self, num_actions: int) -> None:
        self.num_actions = num_actions

    def act(self, obs: np.ndarray, first: np.ndarray) -> np.ndarray:
        """(n,) actions from (n, H, W, 3) observations."""
        flat = obs.reshape(len(obs), -1).astype(np.int64)  # (n, H*W*3)
        return (flat * np.arange(1, flat.shape[1] + 1)).sum(1) % self.num_actions  # (n,)


class RecordingPolicy(PixelHashPolicy):
    """Remembers what it was shown."""

    def __init__(self, num_actions: int) -> None:
        super().__init__(num_actions)
        self.seen: list[tuple[np.ndarray, np.ndarray]] = []

    def act(self, obs: np.ndarray, first: np.ndarray) -> np.ndarray:
        """Record (obs, first), then act."""
        self.seen.append((obs.copy(), first.copy()))
        return super().act(obs, first)


def one_at_a_time(game: str, episodes: int, seed: int, **env_kwargs: object) -> list[float]:
    """Returns of episodes reset with seeds seed, seed + 1, ..., each run alone in a fresh test env."""
    returns = []
    policy = PixelHashPolicy(int(make_env(game).action_space.n))
    for k in range(episodes):
        env = make_env(game, train=False, **env_kwargs)
        obs, _ = env.reset(seed=seed + k)
        first, total = True, 0.0
        while True:
            action = policy.act(obs[None], np.array([first]))[0]
            obs, reward, terminated, truncated, _ = env.step(action)
            first, total = False, total + reward
            if terminated or truncated:
                break
        returns.append(total)
    return returns


@pytest.mark.parametrize("episodes, num_envs", [(7, 3), (5, 8), (1, 1), (20, 6)])
def test_exactly_n_episodes_and_first_flags(episodes: int, num_envs: int) -> None:
    policy = RecordingPolicy(3)
    results = run_episodes(policy, "Catch", episodes=episodes, num_envs=num_envs, seed=0)
    assert len(results) == episodes and all(r.length == 9 for r in results)
    starts = [o for obs, first in policy.seen for o, f in zip(obs, first, strict=True) if f]
    assert len(starts) == episodes  # `first` marks exactly the episodes' first observations
    ball_row = [np.flatnonzero((o == BALL_RGB).all(-1).any(1))[0] * ROWS // 64 for o in starts]
    assert ball_row == [0] * episodes


def test_deterministic_for_a_seed() -> None:
    a = evaluate(PixelHashPolicy(3), "Catch", episodes=50, num_envs=4, seed=1)
    b = evaluate(PixelHashPolicy(3), "Catch", episodes=50, num_envs=4, seed=1)
    c = evaluate(PixelHashPolicy(3), "Catch", episodes=50, num_envs=4, seed=2)
    assert a == b and a != c


def test_equal_to_one_at_a_time_on_catch() -> None:
    batched = evaluate(PixelHashPolicy(3), "Catch", episodes=23, num_envs=4, seed=10)
    assert batched == one_at_a_time("Catch", 23, seed=10)
    assert evaluate(PixelHashPolicy(3), "Catch", episodes=23, num_envs=7, seed=10, vectorization="async") == batched


def test_equal_to_one_at_a_time_on_atari() -> None:
    """Breakout with episodes of different lengths (some slots finish early), returns in episode order."""
    kwargs = {"max_episode_frames": 2000}
    results = run_episodes(PixelHashPolicy(4), "Breakout", episodes=5, num_envs=2, seed=3, **kwargs)
    assert [r.ret for r in results] == one_at_a_time("Breakout", 5, seed=3, **kwargs)
    assert len({r.length for r in results}) > 1


def test_bad_arguments() -> None:
    with pytest.raises(ValueError, match="episodes"):
        evaluate(PixelHashPolicy(3), "Catch", episodes=0)
    with pytest.raises(ValueError, match="vectorization"):
        evaluate(PixelHashPolicy(3), "Catch", episodes=2, vectorization="threads")  # type: ignore[arg-type]


def test_recorded_episodes_are_the_frames_the_policy_saw() -> None:
    policy = RecordingPolicy(3)
    results = run_episodes(policy, "Catch", episodes=5, num_envs=2, seed=4, record=3)
    assert [r.frames is not None for r in results] == [True, True, True, False, False]
    for r in results[:3]:
        assert r.frames.shape == (r.length + 1, 64, 64, 3) and r.frames.dtype == np.uint8
        assert not np.array_equal(r.frames[-1], r.frames[0])  # the final frame is there, not the reset one again
    alone = run_episodes(PixelHashPolicy(3), "Catch", episodes=3, num_envs=1, seed=4, record=3)
    for a, b in zip(alone, results, strict=False):
        assert np.array_equal(a.frames, b.frames)  # the same episode, whatever slot ran it
    assert np.array_equal(results[0].frames[0], policy.seen[0][0][0])  # the first frame is the reset observation
