"""Imagination: shapes, termination masking and returns, gradients only into the actor-critic."""

import pytest
import torch
from torch import nn

from jedi.actor_critic import ActorCritic, ActorCriticConfig
from jedi.imagination import imagine
from jedi.world_model import RewardEndConfig, WorldModel
from tests.models.tiny import random_batch, tiny_dynamics


class FixedLogits(nn.Module):
    """Stands in for R's head so the test decides what R predicts: always reward class +1 and termination."""

    def forward(self, h: torch.Tensor) -> torch.Tensor:
        out = torch.full((*h.shape[:-1], 5), -30.0)
        out[..., 2] = 30.0  # reward class 2 = +1
        out[..., 4] = 30.0  # end class 1 = terminated
        return out + 0 * h[..., :1]


def models(horizon: int = 5) -> tuple[WorldModel, ActorCritic]:
    torch.manual_seed(0)
    wm = WorldModel(tiny_dynamics(), 3, RewardEndConfig(8, (1,), 8, 16))
    ac = ActorCritic(3, (4, 8, 8), ActorCriticConfig(lstm_dim=16, horizon=horizon))
    return wm, ac


def test_shapes_of_an_imagined_batch():
    wm, ac = models()
    traj = imagine(wm, ac.net, random_batch("actor_critic", 6, 4), horizon=5)
    assert traj.logits.shape == (6, 5, 3) and traj.actions.shape == (6, 5) and traj.values.shape == (6, 6)
    assert traj.reward.shape == traj.terminated.shape == traj.mask.shape == (6, 5)
    assert set(traj.reward.unique().tolist()) <= {-1.0, 0.0, 1.0}
    assert traj.mask[:, 0].all()


def test_steps_after_an_imagined_termination_are_masked_and_not_bootstrapped():
    wm, ac = models()
    wm.reward_end.head = FixedLogits()
    traj = imagine(wm, ac.net, random_batch("actor_critic", 4, 4), horizon=5)
    assert traj.terminated.eq(1).all() and traj.reward.eq(1).all()
    assert traj.mask[:, 0].all() and not traj.mask[:, 1:].any()
    loss, logs = ac.loss(random_batch("actor_critic", 4, 4), wm)
    assert logs["imagined_return"] == 1.0  # one rewarded step, then the episode is over
    assert logs["imagined_lambda_return"] == 1.0  # G_0 = r_0: no bootstrap past a termination


def test_the_actor_critic_loss_reaches_only_the_actor_critic():
    wm, ac = models()
    loss, _ = ac.loss(random_batch("actor_critic", 4, 4), wm)
    loss.backward()
    assert all(p.grad is None for p in wm.parameters())
    assert ac.net.lstm.weight_ih.grad is not None and ac.net.value.weight.grad.abs().sum() > 0


def test_segments_shorter_than_the_conditioning_are_refused():
    wm, ac = models()
    with pytest.raises(ValueError, match="at least 4 frames"):
        imagine(wm, ac.net, random_batch("actor_critic", 2, 3), horizon=2)


def test_a_segment_ending_on_a_final_frame_starts_no_rollout():
    wm, ac = models()
    batch = random_batch("actor_critic", 4, 4)
    batch["mask_step"][1, -1] = False  # segment 1 ends on its episode's final observation
    traj = imagine(wm, ac.net, batch, horizon=3)
    assert not traj.mask[1].any() and traj.mask[[0, 2, 3], 0].all()
