"""tools/analysis/reward_predictability.py: the ranking scores by hand, the feature rows, and probes that tell a
reward shown by the outcome from one the context cannot know."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from tools.analysis import reward_predictability as rp


def test_average_precision_and_best_f1_by_hand():
    y, score = np.array([1, 0, 1, 0]), np.array([0.9, 0.8, 0.7, 0.1])
    assert rp.average_precision(y, score) == pytest.approx((1 / 1 + 2 / 3) / 2)  # the positives at ranks 1 and 3
    assert rp.best_f1(y, score) == pytest.approx({"f1": 0.8, "precision": 2 / 3, "recall": 1.0})  # the top 3
    assert rp.average_precision(np.array([0, 1]), np.array([0.5, 0.1])) == pytest.approx(0.5)


def numbered(lengths: list[int]) -> list[rp.Episode]:
    """Episodes whose latents are 100 * episode + t at step t, action t % 3, reward 1 at every step t = 2 mod 5."""
    return [(torch.zeros(n + 1, 1, 1, 1) + (100.0 * k + torch.arange(n + 1.0)).view(-1, 1, 1, 1), torch.arange(n) % 3,
             (torch.arange(n) % 5 == 2).float()) for k, n in enumerate(lengths)]


def test_outcome_and_context_rows_hold_the_steps_they_name():
    episodes = numbered([6, 7])
    x, y = rp.features(episodes, "outcome", 2, 3)
    assert x.shape == (5 + 6, 1 + 1 + 3)  # steps t = 1.. of each episode: z_t, z_t+1, one-hot a_t
    torch.testing.assert_close(x[0], torch.tensor([1.0, 2.0, 0.0, 1.0, 0.0]))  # t = 1: a_1 = 1
    torch.testing.assert_close(y[:5], torch.tensor([0.0, 1.0, 0.0, 0.0, 0.0]))  # r_1..r_5: positive at t = 2
    x, _ = rp.features(episodes, "context", 2, 3)
    assert x.shape == (11, 2 + 2 * 3)
    torch.testing.assert_close(x[5], torch.tensor([100.0, 101.0, 1, 0, 0, 0, 1, 0]))  # episode 1, t = 1: z_0, z_1, a_0, a_1


def random_episodes(count: int, seed: int) -> list[rp.Episode]:
    """Independent Gaussian latents; r_t positive exactly when z_t+1's first value exceeds 1.5 (about 7% of steps)."""
    g = torch.Generator().manual_seed(seed)
    episodes = []
    for _ in range(count):
        z = torch.randn(201, 2, 2, 2, generator=g)
        episodes.append((z, torch.randint(0, 3, (200,), generator=g), (z[1:, 0, 0, 0] > 1.5).float()))
    return episodes


def test_the_outcome_probe_finds_a_reward_the_context_cannot_know():
    results = {r["features"]: r for r in rp.predictability(random_episodes(20, 0), random_episodes(10, 1), 2, 3,
                                                            [0], epochs=60, seed=0)}
    base = results["context"]["base_rate"]
    assert 0.04 < base < 0.1
    assert results["outcome"]["ap"] > 0.85  # a linear function of z_t+1 ranks the positives first
    assert results["context"]["ap"] < 2 * base  # z_t and the actions are independent of r_t


def test_a_part_without_positive_rewards_is_refused():
    silent = [(z, a, torch.zeros_like(r)) for z, a, r in random_episodes(5, 0)]
    with pytest.raises(ValueError, match="no positive reward in the held-out episodes"):
        rp.predictability(random_episodes(5, 0), silent, 2, 3, [0], epochs=1, seed=0)


def test_a_missing_checkpoint_is_a_one_line_error(tmp_path, capsys):
    assert rp.main([str(tmp_path), "--train", str(tmp_path), "--heldout", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("reward_predictability: error: no checkpoint at")
