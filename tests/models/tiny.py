"""Tiny instances of the project's models, small enough for unit tests on CPU."""

from __future__ import annotations

import numpy as np
import torch

from jedi.agent.actor_critic import ActorCritic, ActorCriticConfig
from jedi.agent.imagination import cycling_starts
from jedi.agent.world_model import RewardEndConfig, WorldModel
from jedi.models.dynamics import LatentDiffusion

FRAME = 16  # test frames are 16x16; one 2x pool gives 8x8 latents like the paper's


def tiny_dynamics(num_actions: int = 3, **kwargs) -> LatentDiffusion:
    """JEDI's latent diffusion at 16x16 frames, 4-channel latents, 16 denoiser channels."""
    args = {"encoder_channels": (8, 4), "encoder_downsample": (True, False), "channels": (16,), "cond_dim": 16,
            "frame_size": FRAME} | kwargs
    return LatentDiffusion(num_actions, **args)


def agent_pair(**options) -> tuple:
    """A default tiny Agent and one built with `options` (`channels_last`, `compile`), with the same weights."""
    from jedi.agent.agent import Agent

    torch.manual_seed(0)
    plain = Agent(num_actions=3, dynamics=tiny_dynamics())
    randomize_output_layer(plain.world_model.dynamics)
    other = Agent(num_actions=3, dynamics=tiny_dynamics(), **options)
    other.load_state_dict(plain.state_dict())
    return plain, other


def random_batch(phase: str, batch: int, length: int, num_actions: int = 3, seed: int = 0) -> dict:
    """A batch as OnlineReplayDataModule yields it, filled with random frames, actions, rewards and ends."""
    g = torch.Generator().manual_seed(seed)
    return {
        "phase": phase,
        "obs": torch.randint(0, 256, (batch, length, 3, FRAME, FRAME), dtype=torch.uint8, generator=g),
        "action": torch.randint(0, num_actions, (batch, length), generator=g),
        "reward": torch.randint(-1, 2, (batch, length), generator=g).float() * 3,
        "terminated": torch.rand(batch, length, generator=g) < 0.2,
        "truncated": torch.zeros(batch, length, dtype=torch.bool),
        "mask_obs": torch.ones(batch, length, dtype=torch.bool),
        "mask_step": torch.ones(batch, length, dtype=torch.bool),
    }


def randomize_output_layer(dynamics: LatentDiffusion, scale: float = 0.1) -> None:
    """Give D's zero-initialised output conv random weights, so gradients flow through F from the start."""
    with torch.no_grad():
        dynamics.denoiser.conv_out.weight.normal_(0, scale)


def conditioning_of_each_term(dynamics, batch: dict) -> tuple[list[torch.Tensor], dict]:
    """The conditioning states each loss term of `dynamics.loss(batch)` was given, and the loss's logs."""
    seen = []
    term = dynamics.term

    def spy(x_cond, *args):
        seen.append(x_cond)
        return term(x_cond, *args)

    dynamics.term = spy
    try:
        _, logs = dynamics.loss(batch)
    finally:
        del dynamics.term
    return seen, logs


def rewards_action_2(z_t, a_t, z_next, r_state):
    """R: +1 for action 2, 0 otherwise, never an end (R's logits over {-1, 0, +1} and {continue, end})."""
    logits = torch.full((len(a_t), 3), -30.0)
    logits[:, 1] = torch.where(a_t == 2, -30.0, 30.0)
    logits[:, 2] = torch.where(a_t == 2, 30.0, -30.0)
    end = torch.tensor([30.0, -30.0]).expand(len(a_t), 2)
    return logits, end, r_state


def train_rewarding_action_2(config: ActorCriticConfig, updates: int) -> tuple[ActorCritic, list[dict[str, float]]]:
    """An ActorCritic(config) trained `updates` times (Adam, lr 1e-2) in a tiny world model whose R rewards action 2
    alone, from 8 random segments: (actor_critic, its logs per update)."""
    torch.manual_seed(0)
    wm = WorldModel(tiny_dynamics(), 3, RewardEndConfig(8, (1,), 8, 16))
    wm.read_step = rewards_action_2
    ac = ActorCritic(3, (4, 8, 8), config)
    rng = np.random.default_rng(0)
    batch = {"obs": torch.from_numpy(rng.integers(0, 256, (8, 4, 3, FRAME, FRAME), dtype=np.uint8)),
             "action": torch.zeros(8, 4, dtype=torch.long), "mask_obs": torch.ones(8, 4, dtype=torch.bool)}
    optimizer = torch.optim.Adam(ac.net.parameters(), lr=1e-2)
    logs = []
    for _ in range(updates):
        loss, log = ac.loss(wm, cycling_starts(batch), 8)
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
        logs.append(log)
    return ac, logs
