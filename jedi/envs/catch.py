"""bsuite's Catch as a 64×64 RGB gymnasium env (`jedi/Catch-v0`): a small, fast stand-in for an Atari game in tests."""

from __future__ import annotations

from typing import Any

import gymnasium
import numpy as np
from gymnasium.spaces import Box, Discrete

CATCH_ID = "jedi/Catch-v0"
ROWS, COLUMNS, SIZE = 10, 5, 64
BALL_RGB = np.array([255, 0, 0], dtype=np.uint8)
PADDLE_RGB = np.array([0, 0, 255], dtype=np.uint8)  # ball and paddle in one cell: magenta


class CatchEnv(gymnasium.Env):
    """A ball falls from a random column of row 0, one row per step; catch it with the paddle in the bottom row.

    Actions 0 = left, 1 = stay, 2 = right (the paddle stops at the edges). After 9 steps the ball reaches the
    bottom row and the episode ends: reward +1 if the paddle is under the ball, −1 otherwise, 0 on other steps.
    State: `ball` = (row, column), `paddle` = column.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 10}

    def __init__(self, render_mode: str | None = None, size: int = SIZE) -> None:
        if size < ROWS:
            raise ValueError(f"Catch needs size >= {ROWS} pixels to show its {ROWS} rows, got {size}")
        self.observation_space = Box(low=0, high=255, shape=(size, size, 3), dtype=np.uint8)
        # nearest-neighbour scaling of the 10x5 grid: pixel (y, x) shows cell (row_of[y], column_of[x])
        self._row_of = np.arange(size) * ROWS // size  # (size,)
        self._column_of = np.arange(size) * COLUMNS // size  # (size,)
        self.action_space = Discrete(3)
        self.render_mode = render_mode
        self.ball = (0, 0)
        self.paddle = COLUMNS // 2
        self.steps = 0

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict[str, Any]]:
        """Ball at the top of a uniformly random column, paddle in the middle column."""
        super().reset(seed=seed)
        self.ball = (0, int(self.np_random.integers(COLUMNS)))
        self.paddle = COLUMNS // 2
        self.steps = 0
        return self.render(), self._info()

    def step(self, action: int) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        """Move the paddle, then the ball one row down; score when the ball reaches the bottom row."""
        if not self.action_space.contains(action):
            raise ValueError(f"invalid Catch action {action!r}; expected 0 (left), 1 (stay) or 2 (right)")
        self.paddle = int(np.clip(self.paddle + int(action) - 1, 0, COLUMNS - 1))
        self.ball = (self.ball[0] + 1, self.ball[1])
        self.steps += 1
        terminated = self.ball[0] == ROWS - 1
        reward = (1.0 if self.ball[1] == self.paddle else -1.0) if terminated else 0.0
        return self.render(), reward, terminated, False, self._info()

    def render(self) -> np.ndarray:
        """The board as a (size, size, 3) uint8 image: ball red, paddle blue, on black."""
        grid = np.zeros((ROWS, COLUMNS, 3), dtype=np.uint8)  # (10, 5, 3)
        grid[ROWS - 1, self.paddle] = PADDLE_RGB
        grid[self.ball] |= BALL_RGB
        return grid[self._row_of][:, self._column_of]  # (size, size, 3)

    def get_action_meanings(self) -> list[str]:
        """The actions' names, as ALE names its games' actions."""
        return ["LEFT", "NOOP", "RIGHT"]

    def _info(self) -> dict[str, Any]:
        return {"lives": 1, "frames": self.steps, "life_loss": False}


if CATCH_ID not in gymnasium.registry:
    gymnasium.register(CATCH_ID, entry_point=CatchEnv)
