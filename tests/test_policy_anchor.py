"""The trust region (`model.actor_critic.anchor_weight`): the loss's KL term pulls the policy towards an anchor, the
moving average of the network, which runs beside it in imagination and is kept in the checkpoint."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from jedi.agent.actor_critic import ActorCritic, ActorCriticConfig
from jedi.dream.policy_push import anchor_push
from jedi.models.actor_critic_loss import actor_critic_loss
from tests.models.tiny import train_rewarding_action_2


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


def test_an_anchor_that_follows_at_once_changes_nothing():
    """anchor_rate 1: the anchor is the network at each update, so the KL and its gradient are 0 and the run is the
    run without the anchor, update for update (restarts of imagined episodes included: horizon 2)."""
    plain, plain_logs = train_rewarding_action_2(ActorCriticConfig(lstm_dim=16, horizon=2), updates=6)
    anchored, logs = train_rewarding_action_2(ActorCriticConfig(lstm_dim=16, horizon=2, anchor_weight=1.0, anchor_rate=1.0),
                                              updates=6)
    assert all(log["anchor_kl"] == pytest.approx(0.0, abs=1e-7) for log in logs)
    assert [log["loss"] for log in logs] == pytest.approx([log["loss"] for log in plain_logs], abs=1e-7)
    for a, b in zip(anchored.net.parameters(), plain.net.parameters(), strict=True):
        torch.testing.assert_close(a, b)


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
