"""The env factory against the Atari100k protocol (docs/environments.md), on real ALE games."""

from __future__ import annotations

import csv
from pathlib import Path

import ale_py
import ale_py.roms
import cv2
import gymnasium
import numpy as np
import pytest

import jedi
from jedi.envs import ale_id, make_atari_env, make_env
from jedi.games import ATARI100K, UnknownGameError, games

BREAKOUT_NOOP, BREAKOUT_FIRE = 0, 1
MSPACMAN_LEFT = 3


def rollout(env: gymnasium.Env, actions: list[int], seed: int | None = None) -> tuple[np.ndarray, list[dict]]:
    """Observations (1 + steps, 64, 64, 3) and step infos of one episode under a fixed action sequence."""
    obs, info = env.reset(seed=seed)
    frames, infos = [obs], [info]
    for a in actions:
        obs, _, terminated, truncated, info = env.step(a)
        frames.append(obs)
        infos.append(info)
        if terminated or truncated:
            break
    return np.stack(frames), infos


def shipped_csv(name: str) -> list[dict[str, str]]:
    """A data CSV's rows read from the file itself, as shipped in the package (not through jedi.games)."""
    with (Path(jedi.__file__).parent / "data" / name).open(newline="") as f:
        return list(csv.DictReader(f))


def test_table_is_the_shipped_csvs_in_their_task_order() -> None:
    tasks, reference = shipped_csv("atari100k_tasks.csv"), shipped_csv("atari100k_reference_scores.csv")
    assert list(ATARI100K) == [row["game"] for row in tasks] and len(tasks) == 26
    assert sorted(row["game"] for row in reference) == sorted(ATARI100K)
    scores = {row["game"]: row for row in reference}
    for row in tasks:
        game = ATARI100K[row["game"]]
        assert (game.name, game.num_actions, game.shooter, game.paper_subset) == (
            row["game"], int(row["num_actions"]), {"0": False, "1": True}[row["shooter"]], row["paper_subset"])
        assert (game.random, game.human) == (float(scores[game.name]["random"]), float(scores[game.name]["human"]))
        assert game.random < game.human  # the human reference is above the random one in every game
    assert [row["paper_subset"] for row in tasks].count("AO") == 13
    assert dict(ATARI100K) == games()
    with pytest.raises(TypeError):
        ATARI100K["Pong"] = ATARI100K["Breakout"]  # type: ignore[index]


def test_each_games_action_count_is_its_roms_minimal_action_set() -> None:
    """ALE itself, not the env factory: each game's ROM (its id, CamelCase name without the underscores) loaded in a
    bare ALEInterface."""
    roms = {rom.replace("_", ""): rom for rom in ale_py.roms.get_all_rom_ids()}
    for name, game in ATARI100K.items():
        ale = ale_py.ALEInterface()
        ale.setLoggerMode(ale_py.LoggerMode.Error)
        ale.loadROM(ale_py.roms.get_rom_path(roms[name.lower()]))
        assert len(ale.getMinimalActionSet()) == game.num_actions, name


@pytest.mark.parametrize("game", list(ATARI100K))
def test_every_game_observation_and_actions(game: str) -> None:
    env = make_env(game, seed=0)
    obs, reset_info = env.reset()
    assert obs.shape == (64, 64, 3) and obs.dtype == np.uint8
    assert env.observation_space.shape == (64, 64, 3)
    assert env.action_space.n == ATARI100K[game].num_actions
    obs, _, _, _, info = env.step(env.action_space.n - 1)
    assert obs.shape == (64, 64, 3) and obs.dtype == np.uint8
    assert info["frames"] == reset_info["frames"] + 4 and {"lives", "life_loss"} <= set(info)
    assert env.unwrapped.ale.getFloat("repeat_action_probability") == 0.0


def test_observation_is_resized_max_pool_of_last_two_frames() -> None:
    """Re-do the preprocessing by hand on a raw ALE env (frameskip 1) driven by the same actions."""
    raw = gymnasium.make(ale_id("Pong"), frameskip=1, repeat_action_probability=0.0, full_action_space=False)
    env = make_atari_env("Pong", noop_max=0)
    raw.reset(seed=0)
    env.reset(seed=0)
    actions = np.random.default_rng(0).integers(0, 6, size=40)
    for a in actions:
        frames = [raw.step(a)[0] for _ in range(4)]  # 4 × (210, 160, 3)
        expected = cv2.resize(np.maximum(frames[2], frames[3]), (64, 64), interpolation=cv2.INTER_AREA)  # (64, 64, 3)
        obs = env.step(a)[0]
        np.testing.assert_array_equal(obs, expected)


def test_life_loss_ends_train_episode_and_reset_option_restarts_the_game() -> None:
    env = make_atari_env("Breakout", train=True, seed=0, reset_game_on_life_loss=True)
    _, info = env.reset()
    assert info["lives"] == 5
    steps = 0
    while True:
        _, _, terminated, truncated, info = env.step(BREAKOUT_FIRE)
        steps += 1
        if terminated or truncated:
            break
    assert terminated and not truncated and info["life_loss"] and info["lives"] == 4
    _, info = env.reset()
    assert info["lives"] == 5 and info["frames"] == info["noops"]  # a full game reset


def test_life_loss_by_default_continues_the_game_as_diamond() -> None:
    env = make_atari_env("Breakout", train=True, seed=0)
    env.reset()
    while True:
        obs, _, terminated, _, info = env.step(BREAKOUT_FIRE)
        if terminated:
            break
    frames = info["frames"]
    first, info = env.reset()
    np.testing.assert_array_equal(first, obs)
    assert info["lives"] == 4 and info["frames"] == frames and not info["life_loss"]


def test_test_episode_continues_past_life_losses() -> None:
    env = make_atari_env("Breakout", train=False, seed=0)
    _, info = env.reset()
    lives = [info["lives"]]
    while True:
        _, _, terminated, truncated, info = env.step(BREAKOUT_FIRE)
        if info["life_loss"]:
            lives.append(info["lives"])
            assert not terminated or info["lives"] == 0
        if terminated or truncated:
            break
    assert lives == [5, 4, 3, 2, 1, 0]  # every life lost inside one episode, which ends at game over
    assert terminated and not truncated


def test_noop_starts_in_range_and_vary_with_the_seed() -> None:
    env = make_atari_env("Pong")
    noops = []
    for seed in range(15):
        _, info = env.reset(seed=seed)
        assert 1 <= info["noops"] <= 30 and info["frames"] == info["noops"]
        noops.append(info["noops"])
    assert len(set(noops)) > 5
    _, info = make_atari_env("Pong", noop_max=0).reset(seed=0)
    assert info["noops"] == 0 and info["frames"] == 0


def test_random_frameskip_bounds() -> None:
    env = make_atari_env("Pong", seed=0, frame_skip=(2, 6))
    _, info = env.reset()
    skips = []
    for _ in range(300):
        frames = info["frames"]
        _, _, terminated, truncated, info = env.step(0)
        assert not (terminated or truncated)
        skips.append(info["frames"] - frames)
    assert set(skips) == {2, 3, 4, 5, 6}


def test_frameskip_argument_checked() -> None:
    for bad in [0, (3, 2), (0, 4)]:
        with pytest.raises(ValueError, match="frame_skip"):
            make_atari_env("Pong", frame_skip=bad)


@pytest.mark.parametrize("noop_max", [0, 30])
def test_frame_cap_truncates_at_exactly_that_many_frames(noop_max: int) -> None:
    """Breakout never launches the ball under NOOP, so only the cap can end the episode."""
    env = make_atari_env("Breakout", seed=1, noop_max=noop_max, max_episode_frames=400)
    _, info = env.reset()
    noops, steps = info["noops"], 0
    while True:
        _, _, terminated, truncated, info = env.step(BREAKOUT_NOOP)
        steps += 1
        if terminated or truncated:
            break
    assert truncated and not terminated and info["frames"] == 400
    assert steps == -(-(400 - noops) // 4)  # the last step may be cut short by the cap
    if noop_max == 0:
        assert steps * 4 == 400


@pytest.mark.parametrize("frame_skip", [4, (2, 6)])
def test_seeded_episodes_are_reproducible(frame_skip: int | tuple[int, int]) -> None:
    actions = list(np.random.default_rng(0).integers(0, 6, size=150))
    a, infos_a = rollout(make_atari_env("Pong", seed=7, frame_skip=frame_skip), actions)
    b, _ = rollout(make_atari_env("Pong", frame_skip=frame_skip), actions, seed=7)
    env = make_atari_env("Pong", frame_skip=frame_skip)
    rollout(env, actions[:50], seed=123)  # some history first
    c, _ = rollout(env, actions, seed=7)
    np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(a, c)
    d, infos_d = rollout(make_atari_env("Pong", seed=8, frame_skip=frame_skip), actions)
    assert a.shape != d.shape or (a != d).any()
    assert infos_a[-1]["frames"] != infos_d[-1]["frames"] or infos_a[0]["noops"] != infos_d[0]["noops"]


def test_rewards_are_raw() -> None:
    """MsPacman's pellets are worth 10 points each: rewards are not clipped."""
    env = make_atari_env("MsPacman", seed=0)
    env.reset()
    rewards = [env.step(MSPACMAN_LEFT)[1] for _ in range(150)]
    assert 10.0 in rewards and set(rewards) <= {0.0, 10.0, 20.0, 30.0, 40.0}


@pytest.mark.parametrize("name", ["Pongg", "NotAGame", "CartPole-v1"])
def test_unknown_game_names_are_refused_clearly(name: str) -> None:
    with pytest.raises(UnknownGameError) as err:
        make_env(name)
    message = str(err.value)
    assert isinstance(err.value, ValueError) and repr(name) in message
    assert "valid names: Catch, " in message and "MsPacman" in message


def test_make_atari_env_refuses_catch() -> None:
    with pytest.raises(UnknownGameError, match="not an Atari100k game"):
        make_atari_env("catch")


def test_names_are_case_and_punctuation_insensitive() -> None:
    for name in ["pong", "ALE/Pong-v5", "PONG"]:
        assert make_env(name).unwrapped.spec.id == "ALE/Pong-v5"
    assert make_env("ms_pacman").unwrapped.spec.id == "ALE/MsPacman-v5"
