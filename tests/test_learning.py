"""Something learns, fast enough for the quick tier: D's loss falls on a fixed batch, and the actor-critic
learns the rewarded action of a frozen toy world model in imagination."""

from __future__ import annotations

from functools import partial
from types import SimpleNamespace

import torch
from torch import nn

from jedi.agent.actor_critic import ActorCritic, ActorCriticConfig
from jedi.agent.optim import OptimConfig
from jedi.agent.world_model import WorldModel
from tests.models.tiny import random_batch, randomize_output_layer, tiny_dynamics

STATE = (4, 8, 8)


def test_the_denoisers_loss_falls_on_a_fixed_batch():
    torch.manual_seed(0)
    dynamics = tiny_dynamics()
    randomize_output_layer(dynamics)
    batch = random_batch("dynamics", 4, 6)

    def loss() -> float:
        torch.manual_seed(1)  # the same noise levels and switch draws each time
        with torch.no_grad():
            return sum(dynamics.loss(batch)[0].item() for _ in range(4)) / 4

    before = loss()
    optimizer = torch.optim.Adam(dynamics.parameters(), lr=3e-3)
    for _ in range(40):
        optimizer.zero_grad()
        dynamics.loss(batch)[0].backward()
        optimizer.step()
    assert loss() < 0.7 * before


class Bandit(nn.Module):
    """R of a toy world: reward +1 for action 0, -1 for the others; episodes never end (the horizon truncates them)."""

    pair = False

    def forward(self, z, action, nxt=None, state=None):
        b, t = action.shape
        reward = torch.full((b, t, 3), -9.0)
        reward[..., 0] = torch.where(action == 0, -9.0, 9.0)  # class 0: reward -1
        reward[..., 2] = torch.where(action == 0, 9.0, -9.0)  # class 2: reward +1
        end = torch.tensor([9.0, -9.0]).expand(b, t, 2)
        return reward, end, state if state is not None else (torch.zeros(1, b, 1), torch.zeros(1, b, 1))


def toy_world() -> SimpleNamespace:
    """A frozen world model over random states that stay put: only the action decides the reward."""
    dynamics = SimpleNamespace(num_conditioning=4, imagine_step=lambda z, a, generator=None: z[:, -1])
    encode = lambda obs, mask=None: torch.randn(*obs.shape[:2], *STATE)  # noqa: E731
    world = SimpleNamespace(dynamics=dynamics, reward_end=Bandit(), encode=encode, calibrate=False)
    world.step = partial(WorldModel.step, world)  # the real imagined step (D, then R) over the toy parts
    world.read_step = partial(WorldModel.read_step, world)
    return world


def starts(n: int) -> dict[str, torch.Tensor]:
    """n imagination starts of 4 frames (their content is the toy encoder's noise)."""
    return {"obs": torch.zeros(n, 4, 3, 8, 8, dtype=torch.uint8), "action": torch.randint(0, 3, (n, 4)),
            "mask_obs": torch.ones(n, 4, dtype=torch.bool)}


def test_the_actor_critic_learns_the_rewarded_action_in_imagination():
    torch.manual_seed(0)
    config = ActorCriticConfig(lstm_dim=16, horizon=5, entropy_weight=1e-3,
                               optim=OptimConfig(lr=1e-2, weight_decay=0.0, warmup_steps=1, max_grad_norm=100.0))
    actor_critic = ActorCritic(3, STATE, config)
    optimizer, scheduler = actor_critic.make_optimizer()
    world = toy_world()

    def p_rewarded() -> float:
        logits, _, _ = actor_critic.net(torch.randn(64, *STATE), actor_critic.net.initial_state(64, torch.device("cpu")))
        return logits.softmax(-1)[:, 0].mean().item()

    before = p_rewarded()
    for _ in range(150):
        loss, logs = actor_critic.loss(world, starts, 16)
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
        scheduler.step()
    assert before < 0.5 and p_rewarded() > 0.8  # from a third (3 actions) to most of the probability
    assert logs["imagined_reward"] > 0.5  # the policy's own imagined steps now earn +1 mostly
