"""Imagination as DIAMOND's stream: shapes, restarts after terminations and truncations, persistence, gradients."""

import math

import pytest
import torch
from torch import nn

from jedi.agent.actor_critic import ActorCritic, ActorCriticConfig
from jedi.agent.imagination import ImaginationStream, cycling_starts
from jedi.agent.world_model import RewardEndConfig, WorldModel
from jedi.models.returns import lambda_returns
from tests.models.tiny import random_batch, tiny_dynamics


class FixedLogits(nn.Module):
    """Stands in for R's head so the test decides what R predicts: reward class +1 (or `reward_logits` over
    -1, 0, +1), and termination or not."""

    def __init__(self, terminate: bool, reward_logits: tuple[float, float, float] = (-30.0, -30.0, 30.0)) -> None:
        super().__init__()
        self.terminate = terminate
        self.reward_logits = reward_logits

    def forward(self, h: torch.Tensor) -> torch.Tensor:
        out = torch.full((*h.shape[:-1], 5), -30.0)
        out[..., :3] = torch.tensor(self.reward_logits)  # reward classes 0, 1, 2 = -1, 0, +1
        out[..., 4 if self.terminate else 3] = 30.0  # end class 1 = terminated, 0 = not
        return out + 0 * h[..., :1]


def models(horizon: int = 5) -> tuple[WorldModel, ActorCritic]:
    torch.manual_seed(0)
    wm = WorldModel(tiny_dynamics(), 3, RewardEndConfig(8, (1,), 8, 16))
    ac = ActorCritic(3, (4, 8, 8), ActorCriticConfig(lstm_dim=16, horizon=horizon))
    return wm, ac


class CountingStarts:
    """cycling_starts over a random batch, counting how many segments imagination asked for."""

    def __init__(self, batch_size: int = 4, length: int = 4) -> None:
        self.starts = cycling_starts(random_batch("actor_critic", batch_size, length))
        self.given = 0

    def __call__(self, n: int) -> dict:
        self.given += n
        return self.starts(n)


def test_shapes_of_an_imagined_rollout():
    wm, ac = models()
    traj = ImaginationStream(6, horizon=15).rollout(wm, ac.net, CountingStarts(6), steps=5)
    assert traj.logits.shape == (6, 5, 3) and traj.actions.shape == traj.values.shape == traj.next_values.shape == (6, 5)
    assert traj.reward.shape == traj.terminated.shape == traj.truncated.shape == (6, 5)
    assert set(traj.reward.unique().tolist()) <= {-1.0, 0.0, 1.0}


def test_a_terminated_row_restarts_from_a_new_segment_and_every_step_counts():
    wm, ac = models()
    wm.reward_end.head = FixedLogits(terminate=True)
    starts = CountingStarts(4)
    traj = ImaginationStream(4, horizon=15).rollout(wm, ac.net, starts, steps=5)
    assert traj.terminated.eq(1).all() and traj.reward.eq(1).all()
    assert starts.given == 4 + 4 * 5  # the first rows, then every row again after each of the 5 steps
    returns = lambda_returns(traj.reward, traj.terminated, traj.truncated, traj.next_values)
    assert torch.equal(returns, torch.ones(4, 5))  # G_t = r_t: no bootstrap past a termination


def test_episodes_are_truncated_at_the_horizon_and_carry_on_across_updates():
    wm, ac = models()
    wm.reward_end.head = FixedLogits(terminate=False)
    stream, starts = ImaginationStream(2, horizon=3), CountingStarts(2)
    first = stream.rollout(wm, ac.net, starts, steps=4)
    assert first.truncated[:, 2].eq(1).all() and first.truncated.sum() == 2 and not first.terminated.any()
    second = stream.rollout(wm, ac.net, starts, steps=4)  # lengths carry on: 1 after the first update, so 3 at step 1
    assert second.truncated[:, 1].eq(1).all() and second.truncated.sum() == 2
    assert first.step.tolist() == [[1, 2, 3, 1]] * 2 and second.step.tolist() == [[2, 3, 1, 2]] * 2
    assert starts.given == 2 + 2 + 2
    returns = lambda_returns(first.reward, first.terminated, first.truncated, first.next_values, gamma=0.9)
    torch.testing.assert_close(returns[:, 2], 1 + 0.9 * first.next_values[:, 2])  # a truncation bootstraps fully


def test_the_expected_reward_is_the_mean_of_the_sampled_one():
    wm, ac = models()
    wm.reward_end.head = FixedLogits(terminate=False, reward_logits=(0.0, 0.0, math.log(3.0)))  # P = 1/5, 1/5, 3/5
    expected = ImaginationStream(8, horizon=15, expected_reward=True).rollout(wm, ac.net, CountingStarts(8), steps=4)
    torch.testing.assert_close(expected.reward, torch.full((8, 4), 0.4))  # 3/5 - 1/5
    torch.manual_seed(1)
    sampled = ImaginationStream(500, horizon=15).rollout(wm, ac.net, CountingStarts(500), steps=4)
    assert set(sampled.reward.unique().tolist()) == {-1.0, 0.0, 1.0}
    assert abs(sampled.reward.mean().item() - 0.4) < 0.05  # 2,000 samples: the mean's std is 0.017


def test_the_actor_critic_loss_reaches_only_the_actor_critic():
    wm, ac = models()
    loss, _ = ac.loss(wm, CountingStarts(4), batch_size=4)
    loss.backward()
    assert all(p.grad is None for p in wm.parameters())
    assert ac.net.lstm.weight_ih.grad is not None and ac.net.value.weight.grad.abs().sum() > 0


def test_a_restored_stream_continues_exactly():
    wm, ac = models(horizon=3)
    stream = ImaginationStream(3, horizon=3)
    stream.rollout(wm, ac.net, cycling_starts(random_batch("actor_critic", 3, 4)), steps=2)
    saved = stream.state_dict()
    twin = ImaginationStream(3, horizon=3)
    twin.load_state_dict(saved)
    rng = torch.get_rng_state()
    a = stream.rollout(wm, ac.net, cycling_starts(random_batch("actor_critic", 3, 4, seed=1)), steps=4)
    torch.set_rng_state(rng)
    b = twin.rollout(wm, ac.net, cycling_starts(random_batch("actor_critic", 3, 4, seed=1)), steps=4)
    assert torch.equal(a.actions, b.actions) and torch.equal(a.values, b.values) and torch.equal(a.truncated, b.truncated)


def test_starts_shorter_than_the_conditioning_are_refused():
    wm, ac = models()
    with pytest.raises(ValueError, match="at least 4 frames"):
        ImaginationStream(2, horizon=2).rollout(wm, ac.net, CountingStarts(2, length=3), steps=2)
