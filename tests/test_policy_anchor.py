"""The anchor, a moving average of the actor-critic network that runs beside it in imagination and is kept in the
checkpoint: the trust region (`model.actor_critic.anchor_weight`, a KL term pulling the policy towards the anchor's)
and the target critic (`target_values`, the λ-returns bootstrapped from the anchor's values)."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from jedi.agent.actor_critic import ActorCritic, ActorCriticConfig, bootstrap_values
from jedi.agent.imagination import cycling_starts
from jedi.agent.world_model import RewardEndConfig, WorldModel
from jedi.dream.policy_push import anchor_push
from jedi.models.actor_critic_loss import actor_critic_loss
from jedi.models.returns import lambda_returns
from tests.models.tiny import random_batch, tiny_dynamics, train_rewarding_action_2


def test_the_kl_term_pulls_each_logit_by_the_weight_times_pi_minus_the_anchors():
    g = torch.Generator().manual_seed(0)
    logits = torch.randn(4, 5, 6, generator=g, requires_grad=True)  # (B, T, A)
    anchor = torch.randn(4, 5, 6, generator=g)
    actions, zeros = torch.randint(0, 6, (4, 5), generator=g), torch.zeros(4, 5)
    mask = torch.rand(4, 5, generator=g) < 0.6  # (B, T) the policy's steps
    loss, logs = actor_critic_loss(logits, actions, zeros, zeros, 0.0, 0.0, mask, anchor, 0.3)
    grad, = torch.autograd.grad(loss, logits)  # (B, T, A)
    pi, pi_anchor = logits.detach().softmax(-1), anchor.softmax(-1)
    expected = 0.3 * (pi - pi_anchor) * mask[..., None] / mask.sum()  # zero at the steps outside the mask
    torch.testing.assert_close(grad, expected)
    torch.testing.assert_close(anchor_push(logits.detach(), anchor, 0.3, mask), -grad.sum((0, 1)))
    kl = (pi_anchor * (pi_anchor.log() - pi.log())).sum(-1)[mask].mean()  # (B, T) -> the masked mean
    assert logs["anchor_kl"] == pytest.approx(kl.item(), rel=1e-5) and logs["loss"] == pytest.approx(0.3 * kl.item(), rel=1e-5)


@pytest.mark.parametrize("target_values", [False, True])
def test_an_anchor_that_follows_at_once_changes_nothing(target_values):
    """anchor_rate 1: the anchor is the network at each update, so the KL and its gradient are 0, its values are the
    critic's, and the run is the run without the anchor, update for update (restarts included: horizon 2)."""
    plain, plain_logs = train_rewarding_action_2(ActorCriticConfig(lstm_dim=16, horizon=2), updates=6)
    anchored, logs = train_rewarding_action_2(ActorCriticConfig(lstm_dim=16, horizon=2, anchor_weight=1.0, anchor_rate=1.0,
                                                                target_values=target_values), updates=6)
    assert all(log["anchor_kl"] == pytest.approx(0.0, abs=1e-7) for log in logs)
    assert [log["loss"] for log in logs] == pytest.approx([log["loss"] for log in plain_logs], abs=1e-7)
    for a, b in zip(anchored.net.parameters(), plain.net.parameters(), strict=True):
        torch.testing.assert_close(a, b)


def never_rewards(z_t, a_t, z_next, r_state):
    """R: reward 0 and no end, whatever the step."""
    reward = torch.tensor([-30.0, 30.0, -30.0]).expand(len(a_t), 3)
    return reward, torch.tensor([30.0, -30.0]).expand(len(a_t), 2), r_state


@pytest.mark.parametrize("target_values", [False, True])
def test_with_target_values_the_returns_bootstrap_from_the_anchor_s_values(target_values):
    torch.manual_seed(0)
    wm = WorldModel(tiny_dynamics(), 3, RewardEndConfig(8, (1,), 8, 16))
    wm.read_step = never_rewards
    cfg = ActorCriticConfig(lstm_dim=16, horizon=3, target_values=True, anchor_rate=1e-9)  # the anchor stays put
    ac = ActorCritic(3, (4, 8, 8), cfg)
    with torch.no_grad():
        ac.anchor.value.bias.fill_(5.0)  # the anchor's V is 5 everywhere, the critic's 0 (zero-initialised head)
    batch = random_batch("actor_critic", 4, 4)
    traj = ac.imagination(4).rollout(wm, ac.net, cycling_starts(batch), 3, ac.anchor)
    assert torch.equal(traj.anchor_next_values, torch.full((4, 3), 5.0)) and torch.equal(traj.next_values, torch.zeros(4, 3))
    assert bootstrap_values(traj, cfg) is traj.anchor_next_values
    ac.config.target_values = target_values  # without it, the same anchor runs beside but the critic's 0s are used
    _, logs = ac.loss(wm, cycling_starts(batch), 4)
    returns = lambda_returns(torch.zeros(4, 3), torch.zeros(4, 3), (torch.arange(1, 4) == 3).float().expand(4, 3),
                             torch.full((4, 3), 5.0), cfg.gamma, cfg.lam)  # each row's episode: steps 1..3, truncated
    assert logs["imagined_lambda_return"] == pytest.approx(returns.mean().item() if target_values else 0.0, abs=1e-6)


def test_each_update_moves_the_anchor_a_fraction_rate_of_the_way_to_the_network():
    ac, _ = train_rewarding_action_2(ActorCriticConfig(lstm_dim=16, horizon=5, anchor_weight=0.1, anchor_rate=0.25),
                                     updates=3)
    before = [a.clone() for a in ac.anchor.parameters()]
    ac.update_anchor()
    for a, old, p in zip(ac.anchor.parameters(), before, ac.net.parameters(), strict=True):
        torch.testing.assert_close(a, old + 0.25 * (p - old))
        assert not a.requires_grad
    assert any(not torch.equal(a, p) for a, p in zip(ac.anchor.parameters(), ac.net.parameters(), strict=True))


def test_a_slow_anchor_slows_the_climb_towards_the_rewarded_action():
    config = {"lstm_dim": 16, "horizon": 5, "entropy_weight": 0.0}
    _, free = train_rewarding_action_2(ActorCriticConfig(**config), updates=40)
    _, held = train_rewarding_action_2(ActorCriticConfig(**config, anchor_weight=1.0, anchor_rate=0.01), updates=40)
    share = [np.mean([log["imagined_reward"] for log in logs[-10:]]) for logs in (free, held)]  # P(action 2) taken
    assert share[0] > 0.9  # without the anchor: the policy settles on action 2
    assert 1 / 3 < share[1] < share[0] - 0.2  # with it: still climbing, slower
    assert 0.0 < max(log["anchor_kl"] for log in held) < 1.0


def test_the_anchor_is_in_the_checkpoint_and_an_old_checkpoint_gives_it_the_policy():
    ac, _ = train_rewarding_action_2(ActorCriticConfig(lstm_dim=16, horizon=5, anchor_weight=0.1, anchor_rate=0.1),
                                     updates=3)
    fresh = ActorCritic(3, (4, 8, 8), ac.config)
    fresh.load_state_dict(ac.state_dict())
    for a, b in zip(fresh.anchor.parameters(), ac.anchor.parameters(), strict=True):
        torch.testing.assert_close(a, b)
    without = {k: v for k, v in ac.state_dict().items() if not k.startswith("anchor.")}  # written with the anchor off
    fresh.load_state_dict(without)
    for a, p in zip(fresh.anchor.parameters(), ac.net.parameters(), strict=True):
        torch.testing.assert_close(a, p)
    assert not any(k.startswith("anchor.") for k in ActorCritic(3, (4, 8, 8), ActorCriticConfig()).state_dict())


@pytest.mark.parametrize("kwargs", [{"anchor_weight": -0.1}, {"anchor_rate": 0.0}, {"anchor_rate": 1.5}])
def test_anchor_settings_outside_their_range_are_refused(kwargs):
    with pytest.raises(ValueError, match="anchor"):
        ActorCriticConfig(**kwargs)
