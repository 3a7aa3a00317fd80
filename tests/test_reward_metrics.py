"""R's epoch metrics (torchmetrics): reward recall per class, macro F1, termination F1; reset each epoch, not saved."""

from __future__ import annotations

import pytest
import torch

from jedi.agent.world_model import RewardEndConfig, WorldModel
from tests.models.tiny import tiny_dynamics


def one_hot_logits(classes: list[int], k: int) -> torch.Tensor:
    """Logits (1, T, k) whose argmax is `classes`."""
    return torch.nn.functional.one_hot(torch.tensor([classes]), k).float() * 5


def test_recall_per_class_and_f1_from_the_epochs_predictions():
    wm = WorldModel(tiny_dynamics(), 3, RewardEndConfig(channels=8, depths=(1,), cond_dim=8, lstm_dim=8))
    reward = torch.tensor([[1.0, -1.0, 0.0, 0.0, 5.0]])  # classes 2, 0, 1, 1, 2
    terminated = torch.tensor([[True, False, False, False, False]])
    mask = torch.tensor([[True, True, True, True, False]])  # the last step is padding: not scored
    rew = one_hot_logits([2, 1, 1, 2, 0], 3)  # +1 right, -1 read as 0, 0 right, 0 read as +1, (padding)
    end = one_hot_logits([1, 1, 0, 0, 1], 2)  # the terminal step right, one false alarm
    wm.scored(rew, end, reward, terminated, mask)
    logs = wm.reward_end_metrics()
    assert logs["reward_recall_positive"] == 1.0 and logs["reward_recall_negative"] == 0.0
    assert logs["reward_recall_zero"] == 0.5
    # per-class F1: negative 0; zero: precision 1/2, recall 1/2 -> 1/2; positive: precision 1/2, recall 1 -> 2/3
    assert logs["reward_f1"] == pytest.approx((0 + 0.5 + 2 / 3) / 3)
    assert logs["end_f1"] == pytest.approx(2 / 3)  # precision 1/2, recall 1
    assert wm.reward_end_metrics() == {}  # reset: nothing since


def test_the_metrics_are_not_in_the_state_dict():
    wm = WorldModel(tiny_dynamics(), 3, RewardEndConfig(channels=8, depths=(1,), cond_dim=8, lstm_dim=8))
    assert not [k for k in wm.state_dict() if "recall" in k or "f1" in k]
