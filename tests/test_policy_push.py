"""What pushes the policy's logits in imagination (jedi/dream/policy_push.py): the pushes are the loss's own
gradients, and a reward given to one action pushes that action's logit up."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from torch.distributions import Categorical

from jedi.agent.actor_critic import ActorCritic, ActorCriticConfig
from jedi.agent.world_model import RewardEndConfig, WorldModel
from jedi.datamodules.replay import EpisodeReplay
from jedi.dream.policy_push import entropy_push, logit_push, policy_push
from jedi.models.actor_critic_loss import actor_critic_loss
from tests.models.tiny import FRAME, rewards_action_2, tiny_dynamics
from tools.analysis import policy_push as tool


def test_the_pushes_are_the_descent_directions_of_the_policy_loss_on_the_logits():
    g = torch.Generator().manual_seed(0)
    logits = torch.randn(4, 5, 6, generator=g, requires_grad=True)  # (B, T, A)
    actions, advantage = torch.randint(0, 6, (4, 5), generator=g), torch.randn(4, 5, generator=g)
    dist = Categorical(logits=logits)
    policy = (-dist.log_prob(actions) * advantage).mean()
    grad, = torch.autograd.grad(policy, logits)  # (B, T, A)
    pi = logits.detach().softmax(-1)
    torch.testing.assert_close(logit_push(advantage, actions, pi), -grad.sum((0, 1)))
    bonus = -0.01 * Categorical(logits=logits).entropy().mean()  # the loss's entropy term
    grad, = torch.autograd.grad(bonus, logits)
    torch.testing.assert_close(entropy_push(logits.detach().log_softmax(-1), 0.01), -grad.sum((0, 1)))
    mask = torch.rand(4, 5, generator=g) < 0.5  # (B, T) the policy's steps (policy_steps)
    loss, _ = actor_critic_loss(logits, actions, torch.zeros(4, 5), advantage, 0.01, 0.0, mask)
    grad, = torch.autograd.grad(loss, logits)
    pushed = logit_push(advantage, actions, pi, mask) + entropy_push(logits.detach().log_softmax(-1), 0.01, mask)
    torch.testing.assert_close(pushed, -grad.sum((0, 1)))


def replay_of_random_play(tmp_path, steps: int = 40) -> EpisodeReplay:
    """One episode of random frames and actions, no reward."""
    rng = np.random.default_rng(0)
    replay = EpisodeReplay(tmp_path / "replay", (FRAME, FRAME, 3))
    replay.start_episode(rng.integers(0, 256, (FRAME, FRAME, 3), dtype=np.uint8))
    for t in range(steps):
        replay.add_step(int(rng.integers(0, 3)), 0.0, t == steps - 1, False,
                        rng.integers(0, 256, (FRAME, FRAME, 3), dtype=np.uint8))
    return replay


def models(expected_reward: bool) -> tuple[WorldModel, ActorCritic]:
    torch.manual_seed(0)
    wm = WorldModel(tiny_dynamics(), 3, RewardEndConfig(8, (1,), 8, 16))
    ac = ActorCritic(3, (4, 8, 8), ActorCriticConfig(lstm_dim=16, horizon=5, expected_reward=expected_reward))
    return wm, ac


@pytest.mark.parametrize("expected_reward", [False, True])
def test_a_reward_for_one_action_pushes_that_action_alone_up(tmp_path, expected_reward):
    wm, ac = models(expected_reward)

    wm.read_step = rewards_action_2
    result = policy_push(wm, ac, replay_of_random_play(tmp_path), updates=4, batch_size=16)
    reward = result["reward"]
    assert reward[2] > 0 and reward[0] < 0 and reward[1] < 0
    assert result["steps"] == 4 * 16 * 5 and sum(result["taken"]) == pytest.approx(1.0)
    assert result["entropy"] == pytest.approx(np.log(3), abs=1e-3)  # DIAMOND's zero-initialised heads: uniform
    assert max(abs(x) for x in result["entropy_bonus"]) < 1e-6  # the uniform policy is the entropy's maximum
    by_step = np.array(result["reward_by_step"])  # (H, A): the rewards of each imagined step, summing to the whole
    assert by_step.shape == (5, 3)
    np.testing.assert_allclose(by_step.sum(0), reward, atol=1e-7)
    assert (by_step[:, 2] > 0).all()  # each step's reward is the reward of its own action 2: every step pushes it up


def test_with_a_horizon_of_one_every_reward_is_the_first_steps(tmp_path):
    wm, _ = models(False)
    torch.manual_seed(0)
    ac = ActorCritic(3, (4, 8, 8), ActorCriticConfig(lstm_dim=16, horizon=1, backup_every=3))
    result = policy_push(wm, ac, replay_of_random_play(tmp_path), updates=2, batch_size=8)
    assert np.array(result["reward_by_step"]).shape == (1, 3)
    np.testing.assert_allclose(result["reward_by_step"][0], result["reward"], atol=1e-7)


def test_the_tool_reports_a_missing_checkpoint_in_one_line(tmp_path, capsys):
    (tmp_path / "checkpoints").mkdir()
    assert tool.main([str(tmp_path), "--ckpt", "epoch0040"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("policy_push: error:") and "\n" not in err


def test_the_policy_steps_are_the_first_of_each_imagined_episode(tmp_path):
    wm, _ = models(False)
    wm.read_step = rewards_action_2  # no imagined episode ends before the horizon
    torch.manual_seed(0)
    ac = ActorCritic(3, (4, 8, 8), ActorCriticConfig(lstm_dim=16, horizon=5, policy_steps=2))
    result = policy_push(wm, ac, replay_of_random_play(tmp_path), updates=2, batch_size=8)
    assert result["steps"] == 2 * 8 * 2  # of each update's 5 steps per row (one episode), the first 2
    with pytest.raises(ValueError, match="policy_steps"):
        ActorCriticConfig(policy_steps=0)
