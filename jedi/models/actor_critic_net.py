"""The actor-critic network on states: (optional encoder,) LSTMCell, zero-initialised policy and value heads."""

from __future__ import annotations

import torch
from torch import nn

from jedi.models.blocks import init_lstm
from jedi.models.precision import float32_region

CellState = tuple[torch.Tensor, torch.Tensor]  # (h, c), each (B, lstm_dim)


class ActorCriticNet(nn.Module):
    """pi(a | s) and V(s) with a recurrent core; JEDI feeds the flattened 16x8x8 latent (1024 dims), no encoder."""

    def __init__(self, num_actions: int, in_features: int = 1024, lstm_dim: int = 512, encoder: nn.Module | None = None) -> None:
        super().__init__()
        self.encoder = nn.Flatten() if encoder is None else encoder
        self.lstm = nn.LSTMCell(in_features, lstm_dim)
        self.policy = nn.Linear(lstm_dim, num_actions)
        self.value = nn.Linear(lstm_dim, 1)
        for head in (self.policy, self.value):
            nn.init.zeros_(head.weight)
            nn.init.zeros_(head.bias)
        init_lstm(self.lstm)
        self.lstm_dim = lstm_dim

    def initial_state(self, batch: int, device: torch.device | str) -> CellState:
        """Zero (h, c) for `batch` sequences."""
        zeros = torch.zeros(batch, self.lstm_dim, device=device)
        return zeros, zeros.clone()

    def forward(self, state_t: torch.Tensor, hx: CellState) -> tuple[torch.Tensor, torch.Tensor, CellState]:
        """One step: s_t (B, ...) -> policy logits (B, A), value (B,), next (h, c); the LSTM and heads in float32."""
        x = self.encoder(state_t)  # (B, in_features)
        with float32_region(x):  # recurrent state, logits and values are never rounded to bfloat16
            h, c = self.lstm(x.float(), hx)  # (B, lstm_dim) each
            return self.policy(h), self.value(h).squeeze(-1), (h, c)
