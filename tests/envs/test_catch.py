"""bsuite's Catch: dynamics, rewards, rendering, and its place in the factory."""

from __future__ import annotations

import gymnasium
import numpy as np
import pytest

from jedi.envs import CATCH_ID, evaluate, make_env
from jedi.envs.catch import BALL_RGB, COLUMNS, PADDLE_RGB, ROWS
from jedi.envs.policy import RandomPolicy

LEFT, STAY, RIGHT = 0, 1, 2


def cell(obs: np.ndarray, row: int, column: int) -> np.ndarray:
    """The RGB colour at the centre of one grid cell of a (64, 64, 3) observation."""
    return obs[int((row + 0.5) * 64 / ROWS), int((column + 0.5) * 64 / COLUMNS)]


def test_ball_falls_one_row_per_step_for_nine_steps() -> None:
    env = make_env("Catch", seed=0)
    obs, info = env.reset()
    assert obs.shape == (64, 64, 3) and obs.dtype == np.uint8
    assert info == {"lives": 1, "frames": 0, "life_loss": False}
    game = env.unwrapped
    row, column = game.ball
    assert row == 0 and game.paddle == COLUMNS // 2
    for t in range(1, 10):
        obs, reward, terminated, truncated, info = env.step(STAY)
        assert game.ball == (t, column) and info["frames"] == t and not truncated
        assert terminated == (t == 9) and (reward == 0.0) == (t < 9)
    assert game.ball[0] == ROWS - 1


@pytest.mark.parametrize("seed", range(10))
def test_catching_gives_plus_one_and_missing_minus_one(seed: int) -> None:
    for catch in [True, False]:
        env = make_env("catch", seed=seed)
        env.reset()
        game = env.unwrapped
        target = game.ball[1] if catch else (game.ball[1] + 2) % COLUMNS
        while True:
            action = STAY if game.paddle == target else (RIGHT if game.paddle < target else LEFT)
            _, reward, terminated, _, _ = env.step(action)
            if terminated:
                break
        assert reward == (1.0 if catch else -1.0)


def test_paddle_is_clipped_at_the_edges() -> None:
    env = make_env("Catch", seed=0)
    env.reset()
    for _ in range(4):
        env.step(LEFT)
    assert env.unwrapped.paddle == 0
    for _ in range(5):
        env.step(RIGHT)
    assert env.unwrapped.paddle == COLUMNS - 1


def test_rendering_is_the_grid() -> None:
    env = make_env("Catch", seed=3)
    obs, _ = env.reset()
    row, column = env.unwrapped.ball
    np.testing.assert_array_equal(cell(obs, row, column), BALL_RGB)
    np.testing.assert_array_equal(cell(obs, ROWS - 1, COLUMNS // 2), PADDLE_RGB)
    colours = {tuple(c) for c in obs.reshape(-1, 3)}
    assert colours == {(0, 0, 0), tuple(BALL_RGB), tuple(PADDLE_RGB)}
    assert (obs.reshape(-1, 3) == BALL_RGB).all(1).sum() == pytest.approx(64 * 64 / 50, rel=0.25)


def test_seeding_and_registration() -> None:
    columns = [make_env("Catch", seed=s).reset()[0].tobytes() for s in range(50)]
    again = [gymnasium.make(CATCH_ID).reset(seed=s)[0].tobytes() for s in range(50)]
    assert columns == again and len(set(columns)) == COLUMNS


def test_random_policy_scores_minus_point_six() -> None:
    """The paddle is independent of the uniformly random ball column, so P(catch) = 1/5: E[return] = -0.6."""
    returns = evaluate(RandomPolicy(3, seed=0), "Catch", episodes=1000, num_envs=8, seed=0)
    assert len(returns) == 1000 and set(returns) == {-1.0, 1.0}
    assert np.mean(returns) == pytest.approx(-0.6, abs=0.1)  # 4 standard errors
