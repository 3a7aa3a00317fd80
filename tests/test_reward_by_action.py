"""The imagined reward per action, apart into R's action input and D's outcome (jedi/dream/reward_by_action.py)."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest
import torch

from jedi.datamodules.replay import EpisodeReplay
from jedi.dream.reward_by_action import data_rates, reward_by_action, spearman
from tools.analysis import reward_by_action as tool

N = 4  # conditioning states


def counting_replay(tmp_path, actions: list[int], rewards: list[float]) -> EpisodeReplay:
    """One episode whose frame t has brightness t, with the given actions and rewards."""
    replay = EpisodeReplay(tmp_path / "replay", (2, 2, 3))
    frame = lambda t: np.full((2, 2, 3), t, dtype=np.uint8)  # noqa: E731
    replay.start_episode(frame(0))
    for t, (a, r) in enumerate(zip(actions, rewards, strict=True)):
        replay.add_step(a, r, t == len(actions) - 1, False, frame(t + 1))
    return replay


def test_the_replay_s_rates_are_counted_per_action(tmp_path):
    actions = [t % 3 for t in range(12)]  # action 0 at t = 0, 3, 6, 9; 1 at 1, 4, 7, 10; 2 at 2, 5, 8, 11
    rewards = [-1.0, 1.0, 1.0, 0.0, 1.0] + [0.0] * 7
    rates = data_rates(counting_replay(tmp_path, actions, rewards), num_actions=4)
    assert rates["steps"] == [4, 4, 4, 0]
    assert rates["positive"] == [0.0, 0.5, 0.25, None] and rates["negative"] == [0.25, 0.0, 0.0, None]


class BurnIn:
    """R's burn-in over the context: a pair R returning no recurrent state."""

    pair = True

    def __call__(self, z, actions, nxt=None):
        return torch.zeros(*z.shape[:2], 3), torch.zeros(*z.shape[:2], 2), None


def test_spearman_ranks_ties_at_their_mean():
    assert spearman([1, 2, 2, 3], [1, 2, 3, 4]) == pytest.approx(3 / np.sqrt(10))  # ranks 1, 2.5, 2.5, 4
    assert spearman([3, 1, 2], [30, 10, 20]) == pytest.approx(1.0)
    assert spearman([3, 1, 2], [10, 30, 20]) == pytest.approx(-1.0)
    assert spearman([1, 1, 1], [1, 2, 3]) is None and spearman([1, 2], [1, 2]) is None


def toy_world_model() -> SimpleNamespace:
    """A world model whose state is a frame's brightness and whose D moves it by the action; its R calls a step
    positive when given action 1 or when the outcome moved by 2 or more, else negative when the outcome did not
    move."""

    def read_step(z_t, a_t, z_next, r_state):
        moved = (z_next - z_t)[:, 0]  # (K,)
        positive = (a_t == 1) | (moved > 1.5)  # (K,)
        negative = ~positive & (moved < 0.5)  # (K,)
        logits = torch.stack([negative.float(), torch.full_like(moved, 0.5), positive.float()], -1) * 40 - 20  # (K, 3)
        return logits, torch.zeros(len(z_t), 2), None

    return SimpleNamespace(
        num_actions=3, encode=lambda obs, mask=None: obs.float().mean(dim=(2, 3, 4))[..., None],  # (B, L, 1)
        dynamics=SimpleNamespace(num_conditioning=N, imagine_step=lambda h, a, g: h[:, -1] + a[:, -1:].float()),
        reward_end=BurnIn(), read_step=read_step)


def test_each_reading_gives_the_action_through_r_d_both_or_neither(tmp_path):
    replay = counting_replay(tmp_path, [0] * 20, [0.0] * 20)  # the real action is always 0; the real next moves by 1
    result = reward_by_action(toy_world_model(), replay, contexts=50, seed=3)
    approx = lambda xs: pytest.approx(xs, abs=1e-6)  # noqa: E731
    assert result["imagined"] == {"positive": approx([0, 1, 1]), "negative": approx([1, 0, 0])}
    assert result["outcome_only"] == {"positive": approx([0, 0, 1]), "negative": approx([1, 0, 0])}
    assert result["action_only"] == {"positive": approx([0, 1, 0]), "negative": approx([1, 0, 1])}
    assert result["real_outcome"] == {"positive": approx([0, 1, 0]), "negative": approx([0, 0, 0])}
    assert 0 < result["contexts"] <= 50 and result["data"]["steps"] == [20, 0, 0]
    assert result["agreement"]["imagined"] is None  # one action taken: nothing to rank


def test_no_contexts_is_an_error(tmp_path):
    with pytest.raises(ValueError, match="contexts must be >= 1"):
        reward_by_action(toy_world_model(), counting_replay(tmp_path, [0] * 8, [0.0] * 8), contexts=0)


def test_the_tool_names_a_missing_checkpoint_in_one_line(tmp_path, capsys):
    assert tool.main([str(tmp_path), "--ckpt", "nothing"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("reward_by_action: error:") and "nothing.ckpt" in err and "\n" not in err
