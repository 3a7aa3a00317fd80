"""Batched test episodes: exactly N complete episodes, run in parallel, one batched policy call per step."""

from __future__ import annotations

from dataclasses import dataclass
from functools import partial
from typing import Any, Literal

import gymnasium
import numpy as np
from gymnasium.vector import AsyncVectorEnv, AutoresetMode, SyncVectorEnv, VectorEnv

from jedi.envs.factory import make_env
from jedi.envs.policy import Policy

Vectorization = Literal["sync", "async"]


@dataclass(frozen=True)
class EpisodeResult:
    """One finished test episode: its raw return and its length in agent steps."""

    ret: float
    length: int
    frames: np.ndarray | None = None  # (length + 1, H, W, 3) uint8 when recorded


def evaluate(
    policy: Policy,
    game: str,
    *,
    episodes: int = 100,
    num_envs: int = 8,
    seed: int = 0,
    vectorization: Vectorization = "sync",
    **env_kwargs: Any,
) -> list[float]:
    """Raw returns of `episodes` test episodes (`train=False`), episode k reset with seed `seed + k`, in order of k."""
    results = run_episodes(
        policy, game, episodes=episodes, num_envs=num_envs, seed=seed, vectorization=vectorization, **env_kwargs
    )
    return [r.ret for r in results]


def run_episodes(
    policy: Policy,
    game: str,
    *,
    episodes: int,
    num_envs: int = 8,
    seed: int = 0,
    vectorization: Vectorization = "sync",
    record: int = 0,
    **env_kwargs: Any,
) -> list[EpisodeResult]:
    """Return and length of episodes 0..episodes-1 (seeds `seed + k`), run on `num_envs` envs in parallel.

    Each env slot runs the next episode not yet started when its episode ends, and is parked (its steps cost
    nothing, its output is ignored) once all have started, so every episode runs to its end whatever its length:
    no bias toward short ones. The first `record` episodes keep their frames.
    The result does not depend on `num_envs` for a policy that acts on each row of the batch independently.
    """
    if episodes < 1 or num_envs < 1:
        raise ValueError(f"episodes and num_envs must be >= 1, got {episodes} and {num_envs}")
    n = min(num_envs, episodes)
    vec = _vector_env(game, n, vectorization, env_kwargs)
    try:
        return _run(vec, policy, episodes, seed, record)
    finally:
        vec.close()


class Parkable(gymnasium.Wrapper):
    """`reset(options={"park": True})` parks the env: its steps then cost nothing and return its last observation."""

    def __init__(self, env: gymnasium.Env) -> None:
        super().__init__(env)
        self.parked = False
        self.last_obs: np.ndarray | None = None

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict[str, Any]]:
        """Reset the env, or park it when `options["park"]`."""
        self.parked = bool((options or {}).get("park"))
        if not self.parked:
            self.last_obs, info = self.env.reset(seed=seed, options=options)
            return self.last_obs, info
        return self.last_obs, {}

    def step(self, action: int) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        """Step the env, or, when parked, nothing."""
        if self.parked:
            return self.last_obs, 0.0, False, False, {}
        self.last_obs, reward, terminated, truncated, info = self.env.step(action)
        return self.last_obs, reward, terminated, truncated, info


def _test_env(game: str, env_kwargs: dict[str, Any]) -> gymnasium.Env:
    return Parkable(make_env(game, train=False, **env_kwargs))


def _vector_env(game: str, n: int, vectorization: Vectorization, env_kwargs: dict[str, Any]) -> VectorEnv:
    """`n` test envs for `game`, autoreset disabled (`_run` resets each env itself, with its episode's seed)."""
    env_fns = [partial(_test_env, game, env_kwargs) for _ in range(n)]
    if vectorization == "sync":
        return SyncVectorEnv(env_fns, autoreset_mode=AutoresetMode.DISABLED)
    if vectorization == "async":
        return AsyncVectorEnv(env_fns, autoreset_mode=AutoresetMode.DISABLED)
    raise ValueError(f"vectorization must be 'sync' or 'async', got {vectorization!r}")


def _run(vec: VectorEnv, policy: Policy, episodes: int, seed: int, record: int = 0) -> list[EpisodeResult]:
    n = vec.num_envs
    parked = -1
    episode = np.arange(n)  # (n,) the episode each slot runs, `parked` once all have started
    next_episode = n
    ret = np.zeros(n)  # (n,) running return of each slot's episode
    length = np.zeros(n, dtype=np.int64)  # (n,)
    results: dict[int, EpisodeResult] = {}
    obs, _ = vec.reset(seed=[seed + k for k in range(n)])  # (n, H, W, 3)
    first = np.ones(n, dtype=bool)  # (n,)
    frames: dict[int, list[np.ndarray]] = {}  # episode -> its frames so far, for episodes < record
    while len(results) < episodes:
        for i in np.flatnonzero((episode >= 0) & (episode < record)):
            frames.setdefault(int(episode[i]), []).append(obs[i].copy())
        actions = np.asarray(policy.act(obs, first), dtype=np.int64)  # (n,)
        obs, reward, terminated, truncated, _ = vec.step(actions)
        ret += reward
        length += 1
        ended = terminated | truncated  # (n,) never true for a parked slot
        for i in np.flatnonzero(ended):
            k = int(episode[i])
            clip = np.stack([*frames.pop(k), obs[i]]) if k < record else None  # (length + 1, H, W, 3)
            results[k] = EpisodeResult(float(ret[i]), int(length[i]), clip)
            ret[i], length[i] = 0.0, 0
            episode[i] = next_episode if next_episode < episodes else parked
            next_episode += 1
        first = ended & (episode != parked)  # (n,)
        if first.any():
            seeds = [seed + int(k) if f else None for k, f in zip(episode, first, strict=True)]
            obs, _ = vec.reset(seed=seeds, options={"reset_mask": first})  # (n, H, W, 3)
        if (park := ended & (episode == parked)).any():
            obs, _ = vec.reset(options={"reset_mask": park, "park": True})  # (n, H, W, 3)
    return [results[k] for k in range(episodes)]
