"""Segment sampling: padding and masks at episode boundaries, recency weights, seeded determinism."""

import numpy as np
import pytest

from jedi.datamodules.phases import Phase, PhaseError
from jedi.datamodules.replay import EpisodeReplay
from jedi.datamodules.sampling import draw_segments, episode_weights, gather_segments, sample_segments
from tests.helpers import fill, frame


@pytest.fixture
def replay(tmp_path):
    r = EpisodeReplay(tmp_path)
    fill(r, [5, 8, 3, 12, 6, 9, 4, 7])
    return r


def test_segment_before_the_start_is_padded_and_masked(replay):
    s = gather_segments(replay, np.array([1]), np.array([-2]), 6)
    np.testing.assert_array_equal(s.mask_obs[0], [False, False, True, True, True, True])
    np.testing.assert_array_equal(s.mask_step[0], [False, False, True, True, True, True])
    np.testing.assert_array_equal(s.obs[0, :, 0, 0, 0], [0, 0, 2, 2, 2, 2])  # padding is zero
    np.testing.assert_array_equal(s.obs[0, :, 0, 0, 1], [0, 0, 0, 1, 2, 3])
    np.testing.assert_array_equal(s.action[0], [0, 0, 0, 1, 2, 0])


def test_segment_past_the_end_keeps_the_final_observation(replay):
    # episode 0 has 5 steps: observations 0..5 (5 = final), steps 0..4
    s = gather_segments(replay, np.array([0]), np.array([3]), 5)
    np.testing.assert_array_equal(s.mask_obs[0], [True, True, True, False, False])
    np.testing.assert_array_equal(s.mask_step[0], [True, True, False, False, False])
    np.testing.assert_array_equal(s.obs[0, :, 0, 0, 1], [3, 4, 5, 0, 0])
    np.testing.assert_array_equal(s.obs[0, :, 0, 0, 0], [1, 1, 1, 0, 0])
    np.testing.assert_array_equal(s.terminated[0], [False, True, False, False, False])
    np.testing.assert_array_equal(s.reward[0], [3.0, 4.0, 0.0, 0.0, 0.0])


def test_recency_weights_follow_diamond():
    lengths = np.array([5, 8, 3, 12, 6, 9, 4, 7, 2, 10])  # 10 episodes: groups of 2, 2, 2, 4
    p = episode_weights(lengths)
    np.testing.assert_allclose(p, [0.05, 0.05, 0.05, 0.05, 0.05, 0.05, 0.175, 0.175, 0.175, 0.175])
    few = episode_weights(np.array([2, 6, 0]))  # fewer than 4 episodes: by length; empty ones never
    np.testing.assert_allclose(few, [0.25, 0.75, 0.0])
    np.testing.assert_allclose(episode_weights(lengths, None), lengths / lengths.sum())


def test_sampled_episode_frequencies_match_the_weights(replay):
    rng = np.random.default_rng(0)
    ids = []
    for _ in range(200):
        s = sample_segments(replay, rng, 32, 1)
        ids.extend(s.obs[:, 0, 0, 0, 0] - 1)  # channel 0 holds the episode + 1
    freq = np.bincount(ids, minlength=8) / len(ids)
    np.testing.assert_allclose(freq, episode_weights(replay.lengths), atol=0.02)


@pytest.mark.parametrize("beyond_end", [False, True])
def test_every_segment_contains_a_real_step_and_respects_beyond_end(replay, beyond_end):
    rng = np.random.default_rng(1)
    s = sample_segments(replay, rng, 4096, 19, beyond_end=beyond_end)
    assert s.mask_step.any(axis=1).all()
    padded_after = s.mask_obs[:, :-1] & ~s.mask_obs[:, 1:]  # a real observation followed by padding
    assert padded_after.any() == beyond_end
    assert (~s.mask_obs[:, 0]).any()  # padding before the start happens either way (short episodes)


def test_without_beyond_end_every_frame_is_one_a_step_was_taken_from(replay):
    # DIAMOND's episodes hold the observations of their steps (the final one aside): D's targets and the frames
    # imagination starts from are never an episode's final observation
    s = sample_segments(replay, np.random.default_rng(2), 4096, 6)
    np.testing.assert_array_equal(s.mask_obs, s.mask_step)
    assert s.mask_step[:, -1].all()
    last = s.obs[:, -1, 0, 0, 1]  # channel 1 holds the observation's index within its episode
    ends = replay.lengths[s.obs[:, -1, 0, 0, 0] - 1] - 1  # the index of each episode's last step
    assert (last <= ends).all() and (last == ends).any()


def test_seeded_sampling_is_deterministic(replay):
    a = sample_segments(replay, np.random.default_rng(7), 32, 19, beyond_end=True)
    b = sample_segments(replay, np.random.default_rng(7), 32, 19, beyond_end=True)
    c = sample_segments(replay, np.random.default_rng(8), 32, 19, beyond_end=True)
    np.testing.assert_array_equal(a.obs, b.obs)
    np.testing.assert_array_equal(a.mask_obs, b.mask_obs)
    assert not np.array_equal(a.obs, c.obs)


def test_empty_replay_cannot_be_sampled(tmp_path):
    with pytest.raises(ValueError, match="no step"):
        sample_segments(EpisodeReplay(tmp_path), np.random.default_rng(0), 2, 3)


def sparse_replay(tmp_path, rewarded: dict[int, set[int]], lengths: list[int]) -> EpisodeReplay:
    """Episodes of the given lengths with reward 1 exactly at the steps `rewarded[episode]`; frame (e, t) marks them."""
    r = EpisodeReplay(tmp_path / "sparse")
    for e, length in enumerate(lengths):
        r.start_episode(frame(e))
        for t in range(length):
            r.add_step(0, 1.0 if t in rewarded.get(e, set()) else 0.0, t == length - 1, False, frame(e, t + 1))
    return r


@pytest.mark.parametrize("beyond_end", [False, True])
def test_rewarded_segments_end_at_a_rewarded_step_s_outcome(tmp_path, beyond_end):
    rewarded = {0: {2}, 2: {0, 9}, 3: {6}}  # episode 3's reward is on its last step
    r = sparse_replay(tmp_path, rewarded, [6, 8, 10, 7])
    s = sample_segments(r, np.random.default_rng(3), 400, 5, beyond_end=beyond_end, reward_fraction=1.0)
    assert s.reward.shape == (400, 5) and (s.reward[:, -2] == 1.0).all()  # the rewarded step is the last step
    assert s.mask_obs[:, -1].all()  # its outcome frame is the segment's last frame
    episode, step = s.obs[:, -2, 0, 0, 0] - 1, s.obs[:, -2, 0, 0, 1]  # frame(e, t) holds e + 1 and t
    drawn = set(zip(episode.tolist(), step.tolist(), strict=True))
    expected = {(e, t) for e, steps in rewarded.items() for t in steps}
    if not beyond_end:
        expected -= {(2, 9), (3, 6)}  # their outcomes are final observations, never in such a segment
        assert not (s.mask_obs & ~s.mask_step).any()
    assert drawn == expected  # every qualifying rewarded step, and only those, uniformly drawn below


def test_a_reward_fraction_mixes_the_batch_and_falls_back_without_rewards(tmp_path):
    r = sparse_replay(tmp_path, {1: {3}}, [6, 8])
    s = sample_segments(r, np.random.default_rng(0), 10, 4, reward_fraction=0.3)
    assert (s.reward[-3:, -2] == 1.0).all()  # 3 of 10 around the reward
    plain = sparse_replay(tmp_path / "plain", {}, [6, 8])
    a = sample_segments(plain, np.random.default_rng(5), 10, 4, reward_fraction=0.5)
    assert a.obs.shape == (10, 4, *plain.frame_shape) and a.mask_step.any(1).all()
    b = sample_segments(plain, np.random.default_rng(5), 10, 4)  # reward_fraction 0 draws as before
    c = gather_segments(plain, *draw_segments(plain.lengths, np.random.default_rng(5), 10, 4), 4)
    np.testing.assert_array_equal(b.obs, c.obs)
    with pytest.raises(PhaseError, match="reward_fraction"):
        Phase(reward_fraction=1.5)
