"""The entropy floor (`model.actor_critic.entropy_floor`): the entropy weight rises while the policy's entropy is
below the floor and falls back to `entropy_weight` above it; a run's adapted weight is in its checkpoint."""

from __future__ import annotations

import math

import numpy as np
import pytest

from jedi.agent.actor_critic import ActorCritic, ActorCriticConfig, adapted_entropy_weight
from tests.models.tiny import train_rewarding_action_2


def test_the_weight_moves_by_the_exponential_of_the_shortfall_within_its_bounds():
    cfg = ActorCriticConfig(entropy_weight=1e-3, entropy_floor=0.5, entropy_floor_rate=2.0, entropy_weight_max=0.1)
    log_a = math.log(18)
    assert adapted_entropy_weight(1e-3, 0.25 * log_a, 18, cfg) == pytest.approx(1e-3 * math.exp(2.0 * 0.25))
    assert adapted_entropy_weight(0.05, 0.75 * log_a, 18, cfg) == pytest.approx(0.05 * math.exp(-2.0 * 0.25))
    assert adapted_entropy_weight(1.2e-3, log_a, 18, cfg) == 1e-3  # never below entropy_weight
    assert adapted_entropy_weight(0.09, 0.0, 18, cfg) == 0.1  # never above entropy_weight_max
    assert adapted_entropy_weight(0.02, 0.5 * log_a, 18, cfg) == pytest.approx(0.02)  # at the floor: unchanged


@pytest.mark.parametrize("kwargs", [{"entropy_floor": 0.0}, {"entropy_floor": 1.0},
                                    {"entropy_floor": 0.5, "entropy_weight": 0.5, "entropy_weight_max": 0.1}])
def test_a_floor_outside_its_range_is_refused(kwargs):
    with pytest.raises(ValueError, match="entropy_floor"):
        ActorCriticConfig(**kwargs)


def train(floor: float | None, updates: int = 60) -> tuple[ActorCritic, list[dict[str, float]]]:
    """The actor-critic trained in a tiny world model whose R rewards action 2 alone: its logs per update."""
    cfg = ActorCriticConfig(lstm_dim=16, horizon=5, entropy_weight=1e-3, entropy_floor=floor, entropy_floor_rate=4.0,
                            entropy_weight_max=1.0)
    return train_rewarding_action_2(cfg, updates)


def test_below_the_floor_the_weight_rises_and_holds_the_entropy_up():
    _, fixed = train(None)
    ac, floored = train(0.5)
    weights = [log["entropy_weight"] for log in floored]
    for k in range(len(floored) - 1):  # each update's weight is the previous one's, adapted to its entropy
        assert weights[k + 1] == pytest.approx(adapted_entropy_weight(weights[k], floored[k]["entropy"], 3, ac.config))
    assert weights[0] == pytest.approx(1e-3) and max(weights) > 0.1  # it rose once the entropy fell below the floor
    assert np.mean([log["entropy"] for log in fixed[-10:]]) < 0.05 * math.log(3)  # without it: collapsed on action 2
    assert np.mean([log["entropy"] for log in floored[-10:]]) > 0.2 * math.log(3)


def test_the_adapted_weight_is_in_the_checkpoint():
    ac, logs = train(0.5, updates=15)
    fresh = ActorCritic(3, (4, 8, 8), ac.config)
    fresh.load_state_dict(ac.state_dict())
    assert fresh.current_entropy_weight() == ac.current_entropy_weight() != pytest.approx(1e-3)
    assert "entropy_weight_adapted" not in ActorCritic(3, (4, 8, 8), ActorCriticConfig()).state_dict()
