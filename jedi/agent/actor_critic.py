"""The `ActorCritic` LightningModule: the policy/value network trained in imagination with λ-returns (DIAMOND's loss)."""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass, field

import lightning as L
import torch
from torch import nn

from jedi.agent.imagination import ImaginationStream, Imagined, Starts
from jedi.agent.optim import Optim, OptimConfig, component_optimizer
from jedi.agent.world_model import WorldModel
from jedi.models.actor_critic_loss import actor_critic_loss
from jedi.models.actor_critic_net import ActorCriticNet
from jedi.models.encoder import Encoder
from jedi.models.returns import lambda_returns


def actor_critic_optim_default() -> OptimConfig:
    """The actor-critic's optimizer: no weight decay, warm-up 100, clip 100."""
    return OptimConfig(weight_decay=0.0, warmup_steps=100, max_grad_norm=100.0)


@dataclass
class ActorCriticConfig:
    """Network size, imagination and loss settings of the actor-critic (the paper's and DIAMOND's values)."""

    lstm_dim: int = 512
    encoder_channels: tuple[int, ...] | None = None  # DIAMOND's own CNN, e.g. [32, 32, 64, 64]; None: flattened state
    encoder_downsample: tuple[bool, ...] | None = None  # a 2x max-pool after each level where true
    horizon: int = 15  # an imagined episode is truncated after this many steps (DIAMOND's WorldModelEnv horizon)
    backup_every: int | None = None  # imagined steps per update (DIAMOND's backup_every); None: the horizon
    gamma: float = 0.985
    lam: float = 0.95
    entropy_weight: float = 1e-3
    # True: each imagined step's reward is R's expected reward P(+1) - P(-1) instead of a class sampled from R
    # (DIAMOND's): the same λ-returns in expectation, without the noise of rare sampled rewards
    expected_reward: bool = False
    # the policy and entropy terms train on the first `policy_steps` steps of each imagined episode only, the critic
    # on every step; None: every step (DIAMOND's). The later steps' states and R's readings of them drift furthest
    # from the real game the policy acts in (docs/atari_cpu.md, "What moves the policy")
    policy_steps: int | None = None
    # the entropy bonus as a floor: while the policy's entropy is below `entropy_floor` x log(num_actions), the
    # entropy weight rises (log weight += entropy_floor_rate x the shortfall as a fraction of log(num_actions), per
    # update), and it falls back towards `entropy_weight`, never below, above it; None: the fixed `entropy_weight`
    # (DIAMOND's). A policy may spread over a few actions, not collapse on one (docs/atari_cpu.md, "A policy spread
    # over a few actions")
    entropy_floor: float | None = None
    entropy_floor_rate: float = 1.0
    entropy_weight_max: float = 0.1
    # a trust region: the loss adds anchor_weight x KL(pi_anchor || pi) over the policy's steps, pi_anchor the policy
    # of an exponential moving average of the network's parameters (anchor_rate per update), so that a push lasting
    # a few updates moves the policy less than one that persists; 0: off (DIAMOND's). docs/atari_cpu.md, "A trust
    # region on the policy"
    anchor_weight: float = 0.0
    anchor_rate: float = 0.005
    # the λ-returns bootstrap from the anchor's values V_anchor(s_t+1) instead of the critic's own: a slow target
    # critic (DreamerV2's target network), so that the critic does not chase its own latest values; false: the
    # critic's (DIAMOND's)
    target_values: bool = False
    value_weight: float = 1.0
    optim: OptimConfig = field(default_factory=actor_critic_optim_default)

    def __post_init__(self) -> None:
        if self.policy_steps is not None and self.policy_steps < 1:
            raise ValueError(f"actor_critic.policy_steps must be >= 1 or null, got {self.policy_steps}")
        if self.entropy_floor is not None and not 0.0 < self.entropy_floor < 1.0:
            raise ValueError(f"actor_critic.entropy_floor must be in (0, 1) or null, got {self.entropy_floor}")
        if self.entropy_floor is not None and not 0.0 < self.entropy_weight <= self.entropy_weight_max:
            raise ValueError("actor_critic.entropy_floor needs 0 < entropy_weight <= entropy_weight_max, got "
                             f"{self.entropy_weight} and {self.entropy_weight_max}")
        if self.anchor_weight < 0.0 or not 0.0 < self.anchor_rate <= 1.0:
            raise ValueError("actor_critic needs anchor_weight >= 0 and 0 < anchor_rate <= 1, got "
                             f"{self.anchor_weight} and {self.anchor_rate}")


def state_encoder(state_shape: tuple[int, ...], config: ActorCriticConfig) -> tuple[nn.Module | None, int]:
    """The actor-critic's own encoder of states (C, H, W) and its output size; (None, C H W) without one (JEDI)."""
    if config.encoder_channels is None:
        return None, math.prod(state_shape)
    channels = tuple(config.encoder_channels)
    downsample = tuple(config.encoder_downsample or (True,) * len(channels))
    c, h, w = state_shape
    shrink = 2 ** sum(bool(d) for d in downsample)
    encoder = nn.Sequential(Encoder(c, channels, downsample, clamp=None), nn.Flatten())
    return encoder, channels[-1] * (h // shrink) * (w // shrink)


def adapted_entropy_weight(weight: float, entropy: float, num_actions: int, config: ActorCriticConfig) -> float:
    """The entropy weight after one update at policy entropy `entropy` (nats): raised by exp(rate x shortfall) while
    below the floor, lowered so above it, within [entropy_weight, entropy_weight_max]."""
    log_a = math.log(num_actions)
    shortfall = config.entropy_floor - entropy / log_a  # > 0: below the floor, as a fraction of log(num_actions)
    adapted = weight * math.exp(config.entropy_floor_rate * shortfall)
    return min(max(adapted, config.entropy_weight), config.entropy_weight_max)


def bootstrap_values(traj: Imagined, config: ActorCriticConfig) -> torch.Tensor:
    """The V(s_t+1) (B, T) the λ-returns bootstrap from: the anchor's with `target_values`, else the critic's."""
    return traj.anchor_next_values if config.target_values else traj.next_values


def policy_mask(traj: Imagined, config: ActorCriticConfig) -> torch.Tensor | None:
    """The imagined steps (B, T) the policy term trains on: those at places <= `policy_steps`; None: every step."""
    return None if config.policy_steps is None else traj.step <= config.policy_steps


def anchor_from_policy(module: nn.Module, state_dict: dict, prefix: str, *args: object) -> None:
    """Load hook: a checkpoint written without the anchor gives it the policy network's parameters."""
    for key in [k for k in state_dict if k.startswith(prefix + "net.")]:
        state_dict.setdefault(prefix + "anchor." + key[len(prefix + "net."):], state_dict[key])


class ActorCritic(L.LightningModule):
    """pi and V on the world model's states; `loss(world_model, starts, batch_size)` continues the imagination
    stream (`jedi.agent.imagination.ImaginationStream`) for one update and returns (loss, logs)."""

    def __init__(self, num_actions: int, state_shape: tuple[int, ...], config: ActorCriticConfig | None = None) -> None:
        super().__init__()
        self.config = config or ActorCriticConfig()
        encoder, in_features = state_encoder(state_shape, self.config)
        self.net = ActorCriticNet(num_actions, in_features, self.config.lstm_dim, encoder)
        self.stream: ImaginationStream | None = None
        self.num_actions = num_actions
        if self.config.entropy_floor is not None:  # the adapted weight, in the checkpoint so that a resume goes on
            self.register_buffer("entropy_weight_adapted", torch.tensor(self.config.entropy_weight))
        self.anchor: ActorCriticNet | None = None
        if self.config.anchor_weight > 0 or self.config.target_values:  # `net`'s moving average, in the checkpoint
            self.anchor = copy.deepcopy(self.net).requires_grad_(False)
            self.register_load_state_dict_pre_hook(anchor_from_policy)

    @torch.no_grad()
    def update_anchor(self) -> None:
        """Move the anchor's parameters a fraction `anchor_rate` of the way to the network's (no-op without one)."""
        if self.anchor is not None:
            for a, p in zip(self.anchor.parameters(), self.net.parameters(), strict=True):
                a.lerp_(p, self.config.anchor_rate)

    def current_entropy_weight(self) -> float:
        """The entropy bonus's weight for the next update: the adapted one with `entropy_floor`, else `entropy_weight`."""
        return float(self.entropy_weight_adapted) if self.config.entropy_floor is not None else self.config.entropy_weight

    def imagination(self, batch_size: int) -> ImaginationStream:
        """The run's stream of `batch_size` imagined rows (made on first use)."""
        if self.stream is None or self.stream.batch_size != batch_size:
            self.stream = ImaginationStream(batch_size, self.config.horizon, self.config.expected_reward)
        return self.stream

    def loss(self, world_model: WorldModel, starts: Starts, batch_size: int) -> tuple[torch.Tensor, dict[str, float]]:
        """The next `backup_every` imagined steps (world model frozen), then REINFORCE with a value baseline + value loss;
        with `entropy_floor`, the entropy weight is adapted to this update's entropy for the next one; with an anchor
        (`anchor_weight`, `target_values`), it first moves towards the network as the previous update left it."""
        cfg = self.config
        self.update_anchor()
        traj = self.imagination(batch_size).rollout(world_model, self.net, starts, cfg.backup_every or cfg.horizon,
                                                    self.anchor)
        returns = lambda_returns(traj.reward, traj.terminated, traj.truncated, bootstrap_values(traj, cfg), cfg.gamma, cfg.lam)
        weight = self.current_entropy_weight()
        loss, logs = actor_critic_loss(traj.logits, traj.actions, traj.values, returns, weight,
                                       cfg.value_weight, policy_mask(traj, cfg), traj.anchor_logits, cfg.anchor_weight)
        if cfg.entropy_floor is not None:
            self.entropy_weight_adapted.fill_(adapted_entropy_weight(weight, logs["entropy"], self.num_actions, cfg))
            logs["entropy_weight"] = weight
        logs["imagined_reward"] = traj.reward.mean().item()
        logs["imagined_lambda_return"] = returns.mean().item()
        logs["imagined_termination"] = traj.terminated.mean().item()
        return loss, logs

    def make_optimizer(self) -> Optim:
        """AdamW (no weight decay) with warm-up, over the network's parameters."""
        return component_optimizer(self, self.net.parameters(), self.config.optim)
