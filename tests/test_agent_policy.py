"""The agent as a batched policy: valid actions, one recurrent state per env, reset on a new episode."""

import io

import numpy as np
import torch

from jedi.agent.policy import AgentPolicy
from jedi.agent.world_model import RewardEndConfig, WorldModel
from jedi.models.actor_critic_net import ActorCriticNet
from tests.models.tiny import FRAME, tiny_dynamics


def policy(seed: int = 0) -> AgentPolicy:
    torch.manual_seed(0)
    wm = WorldModel(tiny_dynamics(), 3, RewardEndConfig(8, (1,), 8, 16))
    net = ActorCriticNet(3, 4 * 8 * 8, 16)
    for p in net.parameters():
        torch.nn.init.normal_(p, 0, 0.5)
    return AgentPolicy(wm, net, seed=seed)


def frames(n: int, seed: int = 0) -> np.ndarray:
    return np.random.default_rng(seed).integers(0, 256, (n, FRAME, FRAME, 3), dtype=np.uint8)


def test_actions_are_valid_and_seeded():
    obs, first = frames(5), np.ones(5, dtype=bool)
    a = policy(1).act(obs, first)
    assert a.dtype == np.int64 and a.shape == (5,) and ((0 <= a) & (a < 3)).all()
    runs = [np.concatenate([p.act(obs, first) for _ in range(20)]) for p in (policy(1), policy(1), policy(2))]
    assert (runs[0] == runs[1]).all() and (runs[0] != runs[2]).any()


def test_the_recurrent_state_is_reset_only_for_new_episodes():
    pi = policy()
    obs = frames(2)
    pi.act(obs, np.array([True, True]))
    fresh = pi.hx[0].clone()
    pi.act(obs, np.array([True, False]))
    assert torch.equal(pi.hx[0][0], fresh[0])  # env 0 started over: same state as after its first frame
    assert not torch.equal(pi.hx[0][1], fresh[1])  # env 1 carried its state to a second step


def test_a_policy_restored_from_its_state_dict_continues_with_the_same_actions():
    obs, first = frames(4), np.ones(4, dtype=bool)
    pi = policy(1)
    for _ in range(3):
        pi.act(obs, first)
        first = np.zeros(4, dtype=bool)
    state = torch.load(save(pi.state_dict()), weights_only=True)  # through a checkpoint file, weights_only
    expected = np.concatenate([pi.act(obs, first) for _ in range(10)])
    restored = policy(2)  # another seed and a fresh LSTM state until the state is loaded
    restored.load_state_dict(state)
    assert (np.concatenate([restored.act(obs, first) for _ in range(10)]) == expected).all()
    fresh = policy(2)
    assert (np.concatenate([fresh.act(obs, first) for _ in range(10)]) != expected).any()


def save(state: dict) -> io.BytesIO:
    buffer = io.BytesIO()
    torch.save(state, buffer)
    buffer.seek(0)
    return buffer
