"""`EnvCollector`: steps the real environment at the start of every epoch and appends to the replay."""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

import lightning as L
import numpy as np
import torch

from jedi.envs import make_env
from jedi.envs.policy import Policy, RandomPolicy
from jedi.envs.snapshot import env_state, restore_env_state


class EnvCollector(L.Callback):
    """DIAMOND's collection schedule with an exact env-step budget, resumable from a checkpoint.

    First epoch: random actions for at least `first_epoch_min_steps` steps, continuing up to
    `first_epoch_max_steps` until `first_epoch_min_rewards` non-zero rewards were seen. Every later epoch:
    `steps_per_epoch` steps with the module's policy (`pl_module.collection_policy(seed)`, else random) and
    epsilon-random actions. Never beyond `budget` env steps in total, resumed runs included. A module policy with
    `state_dict()` (the agent's: its LSTM state and sampler) is checkpointed with the collector, so a resumed run
    acts as the uninterrupted one would.

    Args:
        game: the game collected from (`jedi fit` sets it from `data.game`).
        env_kwargs: keyword arguments of `jedi.envs.make_env` (`jedi fit` sets them from `data.env`).
        budget: env steps collected in the whole run, exactly (the Atari100k budget: 100,000).
        steps_per_epoch: env steps collected with the policy at the start of every epoch after the first.
        first_epoch_min_steps: random-action env steps collected at least in the first epoch.
        first_epoch_max_steps: random-action env steps collected at most in the first epoch.
        first_epoch_min_rewards: the first epoch goes on past its minimum until this many non-zero rewards were seen.
        epsilon: probability of a uniformly random action instead of the policy's at each collection step.
        seed: seed of the training env, the random and epsilon actions and the policy's sampling (`jedi fit` sets it
            from `seed_everything`).
    """

    def __init__(
        self,
        game: str = "Breakout",
        env_kwargs: dict[str, Any] | None = None,
        budget: int = 100_000,
        steps_per_epoch: int = 100,
        first_epoch_min_steps: int = 5_000,
        first_epoch_max_steps: int = 10_000,
        first_epoch_min_rewards: int = 10,
        epsilon: float = 0.01,
        seed: int = 0,
    ) -> None:
        self.game = game
        self.env_kwargs = dict(env_kwargs or {})
        self.budget = budget
        self.steps_per_epoch = steps_per_epoch
        self.first_epoch = (first_epoch_min_steps, first_epoch_max_steps, first_epoch_min_rewards)
        self.epsilon = epsilon
        self.rng = np.random.default_rng(seed)
        self.env_steps = 0
        self.episodes = 0
        self.seed = seed
        self.env = None
        self._module_policy: Policy | None = None
        self._policy_seed: int | None = None  # drawn from `rng` when the module policy is first made
        self._pending_policy_state: dict[str, Any] | None = None  # from a checkpoint, for the policy not yet made
        self._obs: np.ndarray | None = None  # current observation of the open episode; None: reset first
        self._episode_return = 0.0
        self._episode_length = 0

    def setup(self, trainer: L.Trainer, pl_module: L.LightningModule, stage: str) -> None:
        """Create the training environment; a run on a recorded dataset (`data.fixed_replay`) collects nothing."""
        if getattr(trainer.datamodule, "fixed_replay", None) and self.budget:
            raise ValueError(f"collector.budget must be 0 with data.fixed_replay (a recorded dataset is never appended "
                             f"to), got {self.budget}")
        self._ensure_env()

    def _ensure_env(self) -> None:
        """Create the training environment once (seeded: its RNG then drives every reset)."""
        if self.env is None:
            self.env = make_env(self.game, train=True, seed=self.seed, **self.env_kwargs)

    def teardown(self, trainer: L.Trainer, pl_module: L.LightningModule, stage: str) -> None:
        """Close the environment."""
        if self.env is not None:
            self.env.close()
            self.env = None

    def _policy(self, pl_module: L.LightningModule, random: bool) -> Policy:
        """The module's collection policy (made once: it keeps its recurrent state), or random actions."""
        make = getattr(pl_module, "collection_policy", None)
        if random or make is None:
            return RandomPolicy(self.env.action_space.n, seed=int(self.rng.integers(2**63)))
        if self._module_policy is None:
            if self._policy_seed is None:
                self._policy_seed = int(self.rng.integers(2**63))
            self._module_policy = make(self._policy_seed)
            if self._pending_policy_state is not None:
                self._module_policy.load_state_dict(self._pending_policy_state)
                self._pending_policy_state = None
        return self._module_policy

    def on_train_epoch_start(self, trainer: L.Trainer, pl_module: L.LightningModule) -> None:
        """Collect this epoch's steps into the datamodule's replay and log what happened."""
        if self.env_steps >= self.budget:
            return
        first = self.env_steps == 0
        replay = trainer.datamodule.replay
        start, returns, lengths = time.perf_counter(), [], []
        if first:
            min_steps, max_steps, min_rewards = self.first_epoch

            def stop(steps: int, nonzero: int) -> bool:
                return steps >= max_steps or (steps >= min_steps and nonzero >= min_rewards)

            policy, epsilon = self._policy(pl_module, random=True), 0.0
        else:

            def stop(steps: int, nonzero: int) -> bool:
                return steps >= self.steps_per_epoch

            policy, epsilon = self._policy(pl_module, random=False), self.epsilon
        steps = self._collect(replay, policy, epsilon, stop, returns, lengths)
        elapsed = time.perf_counter() - start
        logs = {"env/steps": float(self.env_steps), "env/episodes": float(self.episodes),
                "env/collect_s": elapsed, "env/steps_per_s": steps / max(elapsed, 1e-9)}
        if returns:
            logs |= {"env/return": float(np.mean(returns)), "env/episode_length": float(np.mean(lengths))}
        pl_module.log_dict(logs, on_step=False, on_epoch=True)

    def _collect(
        self,
        replay: Any,
        policy: Policy,
        epsilon: float,
        stop: Callable[[int, int], bool],
        returns: list[float],
        lengths: list[int],
    ) -> int:
        """Step until `stop(steps, non-zero rewards seen)` or the budget; finished episodes' returns and lengths are appended."""
        steps = nonzero = 0
        first = np.array([False])
        while not stop(steps, nonzero) and self.env_steps < self.budget:
            if self._obs is None:
                self._obs, _ = self.env.reset()  # seeded once, at creation: the env's RNG drives every reset
                replay.start_episode(self._obs)
                self._episode_return, self._episode_length = 0.0, 0
                first = np.array([True])
            action = int(policy.act(self._obs[None], first)[0])
            if epsilon and self.rng.random() < epsilon:
                action = int(self.rng.integers(self.env.action_space.n))
            obs, reward, terminated, truncated, _ = self.env.step(action)
            replay.add_step(action, float(reward), bool(terminated), bool(truncated), obs)
            nonzero += reward != 0
            self._episode_return += float(reward)
            self._episode_length += 1
            self.env_steps += 1
            steps += 1
            first = np.array([False])
            self._obs = obs
            if terminated or truncated:
                returns.append(self._episode_return)
                lengths.append(self._episode_length)
                self.episodes += 1
                self._obs = None
        return steps

    def state_dict(self) -> dict[str, Any]:
        """Env-step count, episodes, RNG, the module policy's seed and state, the env (its RNG decides every later
        reset, also when no episode is open) and the open episode (totals, obs)."""
        policy_state = getattr(self._module_policy, "state_dict", None)
        state = {"env_steps": self.env_steps, "episodes": self.episodes, "rng": self.rng.bit_generator.state,
                 "policy_seed": self._policy_seed, "policy": policy_state() if policy_state else self._pending_policy_state,
                 "env": None if self.env is None else env_state(self.env), "open_episode": None}
        if self._obs is not None:
            state["open_episode"] = {"return": self._episode_return, "length": self._episode_length,
                                     "obs": torch.from_numpy(self._obs.copy())}
        return state

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Resume from a checkpoint; the open episode continues exactly where the checkpoint left it."""
        self.env_steps = int(state["env_steps"])
        self.episodes = int(state["episodes"])
        self.rng.bit_generator.state = state["rng"]
        self._policy_seed, self._pending_policy_state = state.get("policy_seed"), state.get("policy")
        self._module_policy = None
        self._obs = None
        episode = state["open_episode"]
        snapshot = state.get("env") or (episode or {}).get("env")  # checkpoints before the env was kept between episodes
        if snapshot is not None:
            self._ensure_env()
            restore_env_state(self.env, snapshot)
        if episode is not None:
            self._obs = episode["obs"].numpy().copy()
            self._episode_return, self._episode_length = float(episode["return"]), int(episode["length"])


def find_collector(trainer: L.Trainer) -> EnvCollector | None:
    """The trainer's EnvCollector callback, if it has one."""
    return next((c for c in trainer.callbacks if isinstance(c, EnvCollector)), None)
