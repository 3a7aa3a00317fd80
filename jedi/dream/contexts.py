"""Dream contexts: `num_conditioning` real frames from the replay and the real continuation that followed them."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from jedi.datamodules.replay import EpisodeReplay


@dataclass
class Contexts:
    """K contexts of n real frames and the up-to-H real steps after them (zero-padded past the episode's end)."""

    obs: torch.Tensor  # (K, n, 3, H, W) uint8: the conditioning frames
    action: torch.Tensor  # (K, n - 1) the real actions between them
    real_obs: torch.Tensor  # (K, H, 3, H, W) uint8: the real frames that followed
    real_action: torch.Tensor  # (K, H) the real action before each of them
    real_reward: torch.Tensor  # (K, H) its real reward
    real_terminated: torch.Tensor  # (K, H) 0/1
    real_length: torch.Tensor  # (K,) how many of the H steps the episode had

    @property
    def valid(self) -> torch.Tensor:
        """(K, H) true where a real step exists."""
        steps = torch.arange(self.real_action.shape[1])  # (H,)
        return steps[None] < self.real_length[:, None]


def sample_contexts(replay: EpisodeReplay, rng: np.random.Generator, count: int, n: int, horizon: int) -> Contexts:
    """`count` contexts from random episodes with at least n frames, each starting at a random frame."""
    episodes = np.flatnonzero(replay.lengths >= n - 1)
    if not len(episodes):
        raise ValueError(f"no episode of the replay has {n} frames")
    h, w, c = replay.frame_shape
    out = {"obs": [], "action": [], "real_obs": np.zeros((count, horizon, h, w, c), np.uint8),
           "real_action": np.zeros((count, horizon), np.int64), "real_reward": np.zeros((count, horizon), np.float32),
           "real_terminated": np.zeros((count, horizon), np.float32), "real_length": np.zeros(count, np.int64)}
    for i, k in enumerate(rng.choice(episodes, count)):
        episode = replay.episode(int(k))
        steps = len(episode["action"])
        start = int(rng.integers(0, steps - (n - 1) + 1))  # frames start..start+n-1 exist
        out["obs"].append(episode["obs"][start:start + n])
        out["action"].append(episode["action"][start:start + n - 1])
        first = start + n - 1  # the step from the last conditioning frame
        m = min(horizon, steps - first)
        out["real_length"][i] = m
        out["real_obs"][i, :m] = episode["obs"][first + 1:first + 1 + m]
        for name in ("action", "reward", "terminated"):
            out[f"real_{name}"][i, :m] = episode[name][first:first + m]
    obs = torch.as_tensor(np.stack(out.pop("obs"))).permute(0, 1, 4, 2, 3)  # (K, n, 3, H, W)
    real_obs = torch.as_tensor(out.pop("real_obs")).permute(0, 1, 4, 2, 3)  # (K, H, 3, H, W)
    action = torch.as_tensor(np.stack(out.pop("action")).astype(np.int64))  # (K, n - 1)
    return Contexts(obs=obs, action=action, real_obs=real_obs, **{k: torch.as_tensor(v) for k, v in out.items()})
