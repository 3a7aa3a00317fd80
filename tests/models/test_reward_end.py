"""The reward/termination model R: reward classes, masked cross-entropy, both input pairings."""

import math

import pytest
import torch

from jedi.models.reward_end import RewardEndModel, reward_class, reward_end_loss


def test_reward_classes_are_the_sign_of_the_raw_reward():
    assert reward_class(torch.tensor([-7.0, -1.0, 0.0, 0.5, 4.0])).tolist() == [0, 0, 1, 2, 2]


def test_cross_entropy_matches_a_hand_computed_value():
    reward_logits = torch.tensor([[[0.0, math.log(3), 0.0]]])  # p(class 1) = 3/5
    end_logits = torch.tensor([[[math.log(4), 0.0]]])  # p(not terminated) = 4/5
    loss, logs = reward_end_loss(reward_logits, end_logits, torch.tensor([[0.0]]), torch.tensor([[True]]),
                                 torch.tensor([[True]]))
    assert logs["loss_reward"] == pytest.approx(-math.log(3 / 5))
    assert logs["loss_end"] == pytest.approx(-math.log(1 / 5))
    assert loss.item() == pytest.approx(-math.log(3 / 5) - math.log(1 / 5))


def test_masked_steps_do_not_count():
    torch.manual_seed(0)
    rew, end = torch.randn(2, 5, 3), torch.randn(2, 5, 2)
    reward, terminated = torch.randint(-1, 2, (2, 5)).float(), torch.rand(2, 5) < 0.5
    mask = torch.ones(2, 5, dtype=torch.bool)
    mask[1, 3:] = False
    loss, _ = reward_end_loss(rew, end, reward, terminated, mask)
    rew2, reward2 = rew.clone(), reward.clone()
    rew2[1, 3:] = 100.0
    reward2[1, 3:] = -1.0
    assert torch.allclose(reward_end_loss(rew2, end, reward2, terminated, mask)[0], loss)
    assert not torch.allclose(reward_end_loss(rew2, end, reward2, terminated, torch.ones_like(mask))[0], loss)


@pytest.mark.parametrize("pair", [False, True])
def test_shapes_and_a_carried_lstm_state(pair):
    torch.manual_seed(0)
    r = RewardEndModel(4, (4, 8, 8), channels=8, depths=(1,), cond_dim=8, lstm_dim=16, pair=pair)
    z, a = torch.randn(3, 6, 4, 8, 8), torch.randint(0, 4, (3, 6))
    nxt = torch.randn(3, 6, 4, 8, 8) if pair else None
    rew, end, state = r(z, a, nxt)
    assert rew.shape == (3, 6, 3) and end.shape == (3, 6, 2) and state[0].shape == (1, 3, 16)
    # running the sequence in two halves with the state carried over gives the same logits
    rew1, _, s1 = r(z[:, :3], a[:, :3], None if nxt is None else nxt[:, :3])
    rew2, _, _ = r(z[:, 3:], a[:, 3:], None if nxt is None else nxt[:, 3:], s1)
    assert torch.allclose(torch.cat([rew1, rew2], 1), rew, atol=1e-6)


def test_the_action_conditions_the_prediction():
    torch.manual_seed(0)
    r = RewardEndModel(4, (4, 8, 8), channels=8, depths=(1,), cond_dim=8, lstm_dim=16)
    for p in r.parameters():  # the residual blocks' zero-initialised convs would hide the action at init
        torch.nn.init.normal_(p, 0, 0.3)
    z = torch.randn(1, 1, 4, 8, 8)
    assert not torch.allclose(r(z, torch.tensor([[0]]))[0], r(z, torch.tensor([[3]]))[0])


def test_without_the_action_input_the_prediction_does_not_depend_on_the_action():
    torch.manual_seed(0)
    r = RewardEndModel(4, (4, 8, 8), channels=8, depths=(1,), cond_dim=8, lstm_dim=16, pair=True, action_input=False)
    for p in r.parameters():
        torch.nn.init.normal_(p, 0, 0.3)
    z, nxt = torch.randn(1, 2, 4, 8, 8), torch.randn(1, 2, 4, 8, 8)
    reward, end, _ = r(z, torch.tensor([[0, 1]]), nxt)
    reward3, end3, _ = r(z, torch.tensor([[3, 2]]), nxt)
    assert torch.equal(reward, reward3) and torch.equal(end, end3)
    assert not torch.allclose(reward, r(z, torch.tensor([[0, 1]]), torch.randn(1, 2, 4, 8, 8))[0])  # the states count


def test_balanced_cross_entropy_weights_each_example_by_its_class_frequency_to_the_power_minus_balance():
    from jedi.models.reward_end import balanced_cross_entropy

    logits = torch.tensor([[0.0, 5.0, 0.0]] * 4)  # every example predicted as class 1
    target = torch.tensor([1, 1, 1, 2])  # frequencies 3/4 and 1/4
    ce = torch.nn.functional.cross_entropy(logits, target, reduction="none")  # (4,)
    assert balanced_cross_entropy(logits, target, 0.0) == pytest.approx(float(ce.mean()))
    # balance 1: the weights are 4/3 and 4, so both classes count alike: the mean of the two classes' losses
    assert balanced_cross_entropy(logits, target, 1.0) == pytest.approx(float((ce[0] + ce[3]) / 2))
    w = torch.tensor([0.75, 0.75, 0.75, 0.25]) ** -0.5  # balance 0.5: the rare class weighs sqrt(3) x more
    assert balanced_cross_entropy(logits, target, 0.5) == pytest.approx(float((w * ce).sum() / w.sum()))
    one_class = torch.tensor([1, 1, 1, 1])  # no rare class in the batch: the plain mean whatever the balance
    assert balanced_cross_entropy(logits, one_class, 1.0) == pytest.approx(float(ce[:3].mean()))
