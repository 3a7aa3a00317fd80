"""`Agent(channels_last=True)`: NHWC conv weights, the same losses as NCHW, and state dicts that load either way."""

from __future__ import annotations

import torch

from jedi.agent import Agent
from tests.models.tiny import random_batch, randomize_output_layer, tiny_dynamics


def agent_pair() -> tuple[Agent, Agent]:
    """An NCHW agent and an NHWC agent with the same weights."""
    torch.manual_seed(0)
    nchw = Agent(num_actions=3, dynamics=tiny_dynamics())
    randomize_output_layer(nchw.world_model.dynamics)
    nhwc = Agent(num_actions=3, dynamics=tiny_dynamics(), channels_last=True)
    nhwc.load_state_dict(nchw.state_dict())
    return nchw, nhwc


def test_every_conv_weight_is_stored_channels_last() -> None:
    _, nhwc = agent_pair()
    weights = [p for p in nhwc.parameters() if p.dim() == 4]
    assert weights, "the agent has conv weights"
    assert all(p.is_contiguous(memory_format=torch.channels_last) for p in weights)
    # 1x1 kernels are contiguous in both layouts; 3x3 ones are NHWC only
    assert all(not p.is_contiguous() for p in weights if p.shape[-1] > 1 and p.shape[1] > 1)


def test_the_world_model_and_actor_critic_losses_match_nchw() -> None:
    nchw, nhwc = agent_pair()
    for phase, length in (("world_model", 6), ("reward_end", 6), ("actor_critic", 4)):
        batch = random_batch(phase, 4, length)
        torch.manual_seed(1)
        loss_a, _ = nchw.phase_loss(batch)
        torch.manual_seed(1)
        loss_b, _ = nhwc.phase_loss(batch)
        torch.testing.assert_close(loss_b, loss_a, rtol=1e-4, atol=1e-5)


def test_an_nhwc_state_dict_loads_into_an_nchw_agent_with_equal_values() -> None:
    nchw, nhwc = agent_pair()
    fresh = Agent(num_actions=3, dynamics=tiny_dynamics())
    fresh.load_state_dict(nhwc.state_dict())
    for (name, a), b in zip(nchw.state_dict().items(), fresh.state_dict().values(), strict=True):
        assert torch.equal(a, b), name
