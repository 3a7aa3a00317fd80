"""`Agent.load_from_checkpoint` rebuilds any agent, also one built in Python rather than by `jedi fit`."""

from __future__ import annotations

import copy

import lightning as L
import pytest
import torch

from jedi.agent.actor_critic import ActorCriticConfig
from jedi.agent.agent import Agent
from jedi.agent.world_model import RewardEndConfig
from jedi.models.dynamics import DiffusionConfig, LatentDiffusionDecoder, PixelDiffusion
from tests.models.tiny import FRAME, tiny_dynamics


def save(agent: Agent, path) -> None:
    """The checkpoint entries `load_from_checkpoint` reads, as Lightning's Trainer writes them."""
    torch.save({"state_dict": agent.state_dict(), Agent.CHECKPOINT_HYPER_PARAMS_KEY: dict(agent.hparams),
                "pytorch-lightning_version": L.__version__}, path)


AGENTS = {
    "latent": lambda: Agent(3, tiny_dynamics(3, diffusion=DiffusionConfig(sampling_steps=2, sigma_min=0.283)),
                            reward_end=RewardEndConfig(channels=8, depths=(1,), cond_dim=8, lstm_dim=16),
                            actor_critic=ActorCriticConfig(lstm_dim=16, horizon=5), method="mine"),
    "pixel": lambda: Agent(3, PixelDiffusion(3, channels=(8, 8), depths=(1, 1), attention=(False, False), cond_dim=8),
                           reward_end=RewardEndConfig(channels=8, depths=(1,), cond_dim=8, lstm_dim=16)),
    # positional arguments through the subclass's *args reach the parent's parameters by name
    "decoder": lambda: Agent(3, LatentDiffusionDecoder(3, encoder_channels=(8, 4), encoder_downsample=(True, False),
                                                       channels=(16,), cond_dim=16, frame_size=FRAME,
                                                       reconstruction_weight=0.25)),
}


@pytest.mark.parametrize("name", list(AGENTS))
def test_a_python_built_agent_rebuilds_from_its_checkpoint_with_weights_only(name, tmp_path):
    torch.manual_seed(0)
    agent = AGENTS[name]()
    save(agent, tmp_path / "agent.ckpt")
    loaded = Agent.load_from_checkpoint(tmp_path / "agent.ckpt", weights_only=True)
    assert type(loaded.world_model.dynamics) is type(agent.world_model.dynamics)
    assert loaded.world_model.dynamics.config() == agent.world_model.dynamics.config()
    assert loaded.method == agent.method and loaded.actor_critic.config == agent.actor_critic.config
    state = agent.state_dict()
    assert loaded.state_dict().keys() == state.keys()
    assert all(torch.equal(loaded.state_dict()[k], v) for k, v in state.items())


def test_a_plugin_records_its_arguments_by_name_with_the_defaults():
    d = LatentDiffusionDecoder(5, channels=(16,), encoder_channels=(8, 4), encoder_downsample=(True, False),
                               cond_dim=16, frame_size=FRAME, reconstruction_weight=0.5)
    init_args = d.config()["init_args"]
    assert d.config()["class_path"] == "jedi.models.dynamics.latent_decoder.LatentDiffusionDecoder"
    assert init_args["num_actions"] == 5 and init_args["reconstruction_weight"] == 0.5
    assert init_args["channels"] == (16,) and init_args["diffusion"]["sampling_steps"] == 3  # a default, recorded
    assert copy.deepcopy(d).config() == d.config()  # copies keep the arguments
