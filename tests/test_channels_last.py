"""`Agent(channels_last=True)`: NHWC conv weights, the same latents and R loss as NCHW, interchangeable state dicts."""

from __future__ import annotations

import torch

from jedi.agent.agent import Agent
from tests.models.tiny import agent_pair, random_batch, tiny_dynamics


def test_every_conv_weight_is_stored_channels_last() -> None:
    _, nhwc = agent_pair(channels_last=True)
    weights = [p for p in nhwc.parameters() if p.dim() == 4]
    assert weights, "the agent has conv weights"
    assert all(p.is_contiguous(memory_format=torch.channels_last) for p in weights)
    # 1x1 kernels are contiguous in both layouts; 3x3 ones are NHWC only
    assert all(not p.is_contiguous() for p in weights if p.shape[-1] > 1 and p.shape[1] > 1)


def test_the_latents_and_the_reward_end_loss_match_nchw() -> None:
    # the deterministic paths (E, R): the sampled ones (sigma, switching, actions) may flip on 1e-7 differences
    nchw, nhwc = agent_pair(channels_last=True)
    batch = random_batch("reward_end", 4, 6)
    torch.testing.assert_close(nhwc.world_model.encode(batch["obs"]), nchw.world_model.encode(batch["obs"]),
                               rtol=1e-4, atol=1e-5)
    loss_a, _ = nchw.phase_loss(batch)
    loss_b, _ = nhwc.phase_loss(batch)
    torch.testing.assert_close(loss_b, loss_a, rtol=1e-4, atol=1e-5)


def test_weights_trained_in_nhwc_load_into_an_nchw_agent_and_give_its_losses() -> None:
    _, nhwc = agent_pair(channels_last=True)
    optimizer = torch.optim.SGD(nhwc.world_model.reward_end.parameters(), lr=0.1)
    loss, _ = nhwc.phase_loss(random_batch("reward_end", 4, 6, seed=1))
    loss.backward()
    optimizer.step()  # NHWC weights that no NCHW agent has had
    fresh = Agent(num_actions=3, dynamics=tiny_dynamics())
    fresh.load_state_dict(nhwc.state_dict())
    batch = random_batch("reward_end", 4, 6, seed=2)
    torch.testing.assert_close(fresh.phase_loss(batch)[0], nhwc.phase_loss(batch)[0], rtol=1e-4, atol=1e-5)
    assert all(p.is_contiguous() for p in fresh.parameters())  # loading keeps the receiving agent's layout
