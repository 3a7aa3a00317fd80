"""`AgentPolicy`: the trained agent as a batched `Policy` for collection and evaluation (encode, LSTM step, sample)."""

from __future__ import annotations

from typing import Any

import numpy as np
import torch

from jedi.agent.world_model import WorldModel
from jedi.models.actor_critic_net import ActorCriticNet, CellState


class AgentPolicy:
    """Samples a ~ pi(. | E(frame)) per environment, keeping one LSTM state per environment (reset on `first`)."""

    def __init__(self, world_model: WorldModel, net: ActorCriticNet, seed: int | None = None) -> None:
        self.world_model = world_model
        self.net = net
        self.device = next(net.parameters()).device
        self.generator = torch.Generator(self.device)
        if seed is not None:
            self.generator.manual_seed(seed)
        else:
            self.generator.seed()
        self.hx: CellState | None = None

    @torch.no_grad()
    def act(self, obs: np.ndarray, first: np.ndarray) -> np.ndarray:
        """Actions (n,) int64 for frames (n, H, W, 3) uint8; `first` (n,) marks new episodes."""
        frames = torch.from_numpy(np.ascontiguousarray(obs)).to(self.device).permute(0, 3, 1, 2)[:, None]  # (n, 1, 3, H, W)
        z = self.world_model.encode(frames)[:, 0]  # (n, *S)
        n = z.shape[0]
        if self.hx is None or self.hx[0].shape[0] != n:
            self.hx = self.net.initial_state(n, self.device)
        reset = torch.from_numpy(np.asarray(first, dtype=bool)).to(self.device)[:, None]  # (n, 1)
        self.hx = (self.hx[0].masked_fill(reset, 0.0), self.hx[1].masked_fill(reset, 0.0))
        logits, _, self.hx = self.net(z, self.hx)  # (n, A)
        actions = torch.multinomial(logits.softmax(-1), 1, generator=self.generator)[:, 0]  # (n,)
        return actions.cpu().numpy().astype(np.int64)

    def state_dict(self) -> dict[str, Any]:
        """The sampling generator's state and the per-env LSTM state (None before the first step)."""
        return {"generator": self.generator.get_state(), "hx": None if self.hx is None else list(self.hx)}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Continue exactly where `state_dict()` left off: the same next samples from the same recurrent state."""
        self.generator.set_state(state["generator"])
        self.hx = None if state["hx"] is None else (state["hx"][0].to(self.device), state["hx"][1].to(self.device))
