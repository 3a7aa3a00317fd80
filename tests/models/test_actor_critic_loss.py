"""The REINFORCE loss: its sign, the detached advantage, the value target, the entropy bonus, means over B x T."""

import torch

from jedi.models.actor_critic_loss import actor_critic_loss


def setup(advantage_sign: float):
    logits = torch.zeros(1, 1, 3, requires_grad=True)
    values = torch.zeros(1, 1, requires_grad=True)
    returns = torch.full((1, 1), advantage_sign, requires_grad=True)
    return logits, torch.tensor([[1]]), values, returns


def test_a_positive_advantage_makes_the_action_more_likely_and_a_negative_one_less():
    for sign in (1.0, -1.0):
        logits, actions, values, returns = setup(sign)
        loss, _ = actor_critic_loss(logits, actions, values, returns, entropy_weight=0.0, value_weight=0.0)
        loss.backward()
        step = -logits.grad[0, 0]  # a gradient-descent step on the logits
        assert (step[1] > 0) == (sign > 0) and (step[0] < 0) == (sign > 0)


def test_the_advantage_is_detached_and_returns_are_targets_only():
    logits, actions, values, returns = setup(1.0)
    loss, _ = actor_critic_loss(logits, actions, values, returns, entropy_weight=0.0, value_weight=0.0)
    loss.backward()
    assert values.grad is None or torch.all(values.grad == 0)  # the policy term does not train the critic
    assert returns.grad is None


def test_the_value_loss_pulls_values_toward_the_returns():
    logits, actions, values, returns = setup(2.0)
    loss, logs = actor_critic_loss(logits, actions, values, returns, entropy_weight=0.0)
    loss.backward()
    assert logs["loss_value"] == 4.0 and values.grad.item() == -4.0  # d/dV (V - G)^2 at V=0, G=2
    assert returns.grad is None


def test_the_entropy_bonus_pushes_toward_uniform():
    logits = torch.tensor([[[2.0, 0.0, -1.0]]], requires_grad=True)
    loss, logs = actor_critic_loss(logits, torch.tensor([[0]]), torch.zeros(1, 1), torch.zeros(1, 1),
                                   entropy_weight=1.0, value_weight=0.0)
    loss.backward()  # zero advantage: only the entropy term has a gradient
    assert -logits.grad[0, 0, 0] < 0 and -logits.grad[0, 0, 2] > 0  # the likeliest action loses mass


def test_every_imagined_step_counts_equally_in_the_means():
    logits = torch.zeros(1, 2, 3, requires_grad=True)
    values = torch.zeros(1, 2, requires_grad=True)
    returns = torch.tensor([[1.0, 3.0]])
    loss, logs = actor_critic_loss(logits, torch.tensor([[0, 1]]), values, returns, entropy_weight=0.0, value_weight=0.5)
    loss.backward()
    assert logs["loss_value"] == 0.5 * (1 + 9) / 2  # weighted MSE over both steps (DIAMOND's F.mse_loss)
    torch.testing.assert_close(values.grad, torch.tensor([[-0.5, -1.5]]))  # 0.5 * 2 (V - G) / 2
    torch.testing.assert_close(logits.grad[0, 1], 3 * logits.grad[0, 0][[1, 0, 2]])  # advantages 1 and 3


def test_a_policy_mask_keeps_the_policy_and_entropy_terms_to_its_steps_and_the_value_term_to_all():
    g = torch.Generator().manual_seed(0)
    logits, actions = torch.randn(3, 4, 5, generator=g), torch.randint(0, 5, (3, 4), generator=g)
    values, returns = torch.randn(3, 4, generator=g), torch.randn(3, 4, generator=g)
    mask = torch.tensor([[1, 0, 0, 1], [1, 1, 0, 0], [0, 0, 0, 1]], dtype=torch.bool)  # (B, T)
    _, masked = actor_critic_loss(logits, actions, values, returns, 0.01, 1.0, mask)
    _, kept = actor_critic_loss(logits[mask][None], actions[mask][None], values[mask][None], returns[mask][None], 0.01, 1.0)
    _, full = actor_critic_loss(logits, actions, values, returns, 0.01, 1.0)
    assert abs(masked["loss_policy"] - kept["loss_policy"]) < 1e-6 and abs(masked["entropy"] - kept["entropy"]) < 1e-6
    assert masked["loss_value"] == full["loss_value"] and masked["loss_policy"] != full["loss_policy"]
