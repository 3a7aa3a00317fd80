"""R's calibration for imagination (model.reward_end.calibrate): the class weights of `balance` taken out again."""

import pytest
import torch

from jedi.agent.world_model import RewardEndConfig, WorldModel, add_weights, log_mean_weights
from jedi.models.reward_end import balanced_cross_entropy
from tests.models.tiny import random_batch, tiny_dynamics


def test_calibrated_logits_of_a_fit_under_class_weights_give_back_the_class_frequencies():
    # free logits fitted by the weighted cross-entropy converge to p_c proportional to f_c x w_c (far from the
    # frequencies f_c); less log w_c they give f_c again
    target = torch.tensor([1] * 90 + [2] * 8 + [0] * 2)  # (100,) frequencies 0.02, 0.90, 0.08
    frequencies = torch.tensor([0.02, 0.90, 0.08])
    logits = torch.zeros(3, requires_grad=True)
    optimizer = torch.optim.LBFGS([logits], max_iter=200, line_search_fn="strong_wolfe")

    def closure() -> torch.Tensor:
        optimizer.zero_grad()
        loss = balanced_cross_entropy(logits.expand(len(target), 3), target, 0.5)
        loss.backward()
        return loss

    optimizer.step(closure)
    fitted = logits.detach().softmax(-1)  # (3,)
    assert fitted[0] > 2 * frequencies[0]  # the weighted fit over-predicts the rare class
    stats = torch.zeros(2, 3, dtype=torch.float64)
    add_weights(stats, target, 0.5)
    calibrated = (logits.detach() - log_mean_weights(stats).float()).softmax(-1)  # (3,)
    assert calibrated == pytest.approx(frequencies, abs=1e-4)


def test_mean_weights_are_summed_over_batches_and_zero_for_unseen_classes():
    stats = torch.zeros(2, 3, dtype=torch.float64)
    add_weights(stats, torch.tensor([1, 1, 1, 2]), 1.0)  # weights 4/3 x3 and 4, scaled to mean 1: 2/3 and 2
    add_weights(stats, torch.tensor([1, 1]), 1.0)  # one class: weight 1 each
    assert stats[1].tolist() == [0.0, 5.0, 1.0]
    assert stats[0].tolist() == pytest.approx([0.0, 2.0 + 2.0, 2.0])
    expected = [0.0, float(torch.tensor(0.8).log()), float(torch.tensor(2.0).log())]
    assert log_mean_weights(stats).tolist() == pytest.approx(expected)


@pytest.mark.parametrize("calibrate", [False, True])
def test_imagined_step_logits_are_shifted_by_the_weights_seen_in_training_only_when_calibrating(calibrate):
    torch.manual_seed(0)
    wm = WorldModel(tiny_dynamics(), 3, RewardEndConfig(8, (1,), 8, 16, balance=0.5, calibrate=calibrate))
    batch = random_batch("reward_end", 4, 6)
    wm.reward_end_loss(batch)
    assert ("reward_weights" in wm.state_dict()) == calibrate  # checkpointed with the model when it is used
    z = wm.encode(batch["obs"][:, :4])  # (4, 4, *S)
    generator_seed = 3
    _, reward, end, _ = wm.step(z, batch["action"][:, :4], generator=torch.Generator().manual_seed(generator_seed))
    wm.calibrate = False
    _, raw_reward, raw_end, _ = wm.step(z, batch["action"][:, :4], generator=torch.Generator().manual_seed(generator_seed))
    if not calibrate:
        assert torch.equal(reward, raw_reward) and torch.equal(end, raw_end)
        return
    assert wm.reward_weights[1].sum() == batch["mask_step"].sum()  # every step R was trained on is counted
    shift = (raw_reward - reward)  # (4, 3): the same log mean weight on every row
    assert torch.allclose(shift, log_mean_weights(wm.reward_weights).float().expand(4, 3), atol=1e-5)
    assert torch.allclose(raw_end - end, log_mean_weights(wm.end_weights).float().expand(4, 2), atol=1e-5)
