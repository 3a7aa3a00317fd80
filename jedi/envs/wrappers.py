"""The Atari preprocessing wrappers (docs/environments.md), each one step of the protocol, plus first-reset seeding."""

from __future__ import annotations

from typing import Any, SupportsFloat

import cv2
import gymnasium
import numpy as np
from gymnasium.spaces import Box

FrameSkip = int | tuple[int, int]


class NoopReset(gymnasium.Wrapper):
    """On reset, take 1..noop_max raw NOOP frames (uniform, from the env's seeded RNG); `info["noops"]` says how many."""

    def __init__(self, env: gymnasium.Env, noop_max: int) -> None:
        super().__init__(env)
        if noop_max < 0:
            raise ValueError(f"noop_max must be >= 0, got {noop_max}")
        if env.unwrapped.get_action_meanings()[0] != "NOOP":
            raise ValueError("action 0 of the environment is not NOOP")
        self.noop_max = noop_max

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict[str, Any]]:
        """Reset the game, then idle for a random number of frames (0 when noop_max is 0)."""
        obs, info = self.env.reset(seed=seed, options=options)
        noops = int(self.np_random.integers(1, self.noop_max + 1)) if self.noop_max > 0 else 0
        for _ in range(noops):
            obs, _, terminated, truncated, info = self.env.step(0)
            if terminated or truncated:
                obs, info = self.env.reset(options=options)
        info["noops"] = noops
        return obs, info


class MaxPoolFrameSkip(gymnasium.Wrapper):
    """Repeat each action for `frame_skip` raw ALE frames, sum the raw rewards, max-pool the step's last two frames.

    `frame_skip` is an int or a `(low, high)` pair: then the skip is drawn uniformly in [low, high] (inclusive) at
    every step from the env's seeded RNG. A step stops early when the game ends or is truncated. Drives the ALE
    directly (the wrapped env must have frameskip 1 and the minimal action set). `info` carries `lives` and `frames`
    (ALE frames elapsed since the game's reset).
    """

    def __init__(self, env: gymnasium.Env, frame_skip: FrameSkip) -> None:
        super().__init__(env)
        low, high = (frame_skip, frame_skip) if isinstance(frame_skip, int) else frame_skip
        if not 1 <= low <= high:
            raise ValueError(f"frame_skip must be a positive int or a pair 1 <= low <= high, got {frame_skip!r}")
        if getattr(env.unwrapped, "_frameskip", None) != 1:
            raise ValueError("the wrapped ALE env must have frameskip=1")
        self.low, self.high = low, high
        self.ale = env.unwrapped.ale
        self.action_set = self.ale.getMinimalActionSet()
        if len(self.action_set) != env.action_space.n:
            raise ValueError("the wrapped ALE env must use the minimal action set (full_action_space=False)")
        self.frames = np.zeros((2, *env.observation_space.shape), dtype=np.uint8)  # (2, 210, 160, 3) last two frames

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict[str, Any]]:
        """Reset the wrapped env; the observation is the current raw frame."""
        obs, info = self.env.reset(seed=seed, options=options)
        return obs, {**info, **self._info()}

    def step(self, action: int) -> tuple[np.ndarray, SupportsFloat, bool, bool, dict[str, Any]]:
        """Act for one agent step of `skip` frames."""
        skip = self.low if self.low == self.high else int(self.np_random.integers(self.low, self.high + 1))
        ale, ale_action = self.ale, self.action_set[action]
        reward = 0.0
        for t in range(skip):
            reward += ale.act(ale_action)
            ale.getScreenRGB(self.frames[t % 2])
            if ale.game_over():  # game over or truncated
                break
        obs = self.frames[0].copy() if t == 0 else np.maximum(self.frames[0], self.frames[1])  # (210, 160, 3)
        terminated = ale.game_over(with_truncation=False)
        truncated = ale.game_truncated() and not terminated
        return obs, reward, terminated, truncated, self._info()

    def _info(self) -> dict[str, Any]:
        return {"lives": self.ale.lives(), "frames": self.ale.getEpisodeFrameNumber()}


class ResizeObservation(gymnasium.ObservationWrapper):
    """Resize RGB frames to (size, size, 3) with `cv2.INTER_AREA`."""

    def __init__(self, env: gymnasium.Env, size: int) -> None:
        super().__init__(env)
        self.size = size
        self.observation_space = Box(low=0, high=255, shape=(size, size, 3), dtype=np.uint8)

    def observation(self, observation: np.ndarray) -> np.ndarray:
        """(H, W, 3) uint8 -> (size, size, 3) uint8."""
        return cv2.resize(observation, (self.size, self.size), interpolation=cv2.INTER_AREA)  # (size, size, 3)


class LifeLoss(gymnasium.Wrapper):
    """Report `info["life_loss"]` on every step; with `terminate`, a lost life ends the episode (`terminated=True`).

    After such an ending the next unseeded `reset()` continues the game from the next life with the last observation
    as the new episode's first one (DIAMOND's behaviour, the default), or restarts the game when `reset_game`.
    """

    def __init__(self, env: gymnasium.Env, terminate: bool, reset_game: bool = False) -> None:
        super().__init__(env)
        self.terminate = terminate
        self.reset_game = reset_game
        self.lives = 0
        self.resume: tuple[np.ndarray, dict[str, Any]] | None = None

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict[str, Any]]:
        """Reset the game (or continue it after a life-loss ending, see the class docstring)."""
        if self.resume is not None and seed is None:
            obs, info = self.resume
        else:
            obs, info = self.env.reset(seed=seed, options=options)
        self.resume = None
        self.lives = info["lives"]
        return obs, {**info, "life_loss": False}

    def step(self, action: int) -> tuple[np.ndarray, SupportsFloat, bool, bool, dict[str, Any]]:
        """Step, and end the episode on a life loss when `terminate`."""
        obs, reward, terminated, truncated, info = self.env.step(action)
        life_loss = info["lives"] < self.lives
        self.lives = info["lives"]
        if life_loss and self.terminate and not (terminated or truncated):
            terminated = True
            if not self.reset_game:
                self.resume = (obs.copy(), dict(info))
        return obs, reward, terminated, truncated, {**info, "life_loss": life_loss}


class SeedFirstReset(gymnasium.Wrapper):
    """Use `seed` for the first `reset()` that is given none, so a seeded env's episodes are reproducible."""

    def __init__(self, env: gymnasium.Env, seed: int | None) -> None:
        super().__init__(env)
        self.pending_seed = seed

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[Any, dict[str, Any]]:
        """Reset, with the constructor's seed the first time."""
        seed, self.pending_seed = (self.pending_seed if seed is None else seed), None
        return self.env.reset(seed=seed, options=options)
