"""The reward/termination model R: residual blocks with AdaGN on the action, an LSTM, reward-class and end heads."""

from __future__ import annotations

import torch
from torch import nn

from jedi.models.blocks import Downsample, ResBlock, conv3x3, init_lstm
from jedi.models.precision import float32_region

LSTMState = tuple[torch.Tensor, torch.Tensor]  # (h, c), each (1, B, hidden)


class RewardEndModel(nn.Module):
    """Logits of the reward class {-1, 0, 1} and of termination for each step of a latent sequence.

    `pair=False` (the paper's algorithm) reads (z_t, a_t); `pair=True` (DIAMOND's) reads (z_t, z_{t+1}, a_t);
    `action_input=False` drops a_t (every step conditioned on action 0's embedding): R reads the states alone.
    `depths[i]` residual blocks per level, then two self-attention residual blocks (`attention`, DIAMOND's and
    the paper's); DIAMOND's pixel R also halves the resolution between levels (`downsample`), which the paper removes.
    """

    def __init__(
        self,
        num_actions: int,
        state_shape: tuple[int, int, int] = (16, 8, 8),
        channels: int = 32,
        depths: tuple[int, ...] = (2, 2, 2, 2),
        cond_dim: int = 128,
        lstm_dim: int = 512,
        pair: bool = False,
        downsample: bool = False,
        attention: bool = True,
        action_input: bool = True,
    ) -> None:
        super().__init__()
        c, h, w = state_shape
        self.pair, self.action_input = pair, action_input
        self.act_emb = nn.Embedding(num_actions, cond_dim)
        self.conv_in = conv3x3(2 * c if pair else c, channels)
        self.downsamples = nn.ModuleList(Downsample(channels) if downsample and level else nn.Identity()
                                         for level in range(len(depths)))
        self.levels = nn.ModuleList(nn.ModuleList(ResBlock(channels, channels, cond_dim) for _ in range(depth))
                                    for depth in depths)
        self.attention = nn.ModuleList(ResBlock(channels, channels, cond_dim, attention=True) for _ in range(2 * attention))
        shrink = 2 ** (len(depths) - 1) if downsample else 1
        self.lstm = nn.LSTM(channels * (h // shrink) * (w // shrink), lstm_dim, batch_first=True)
        self.head = nn.Sequential(nn.Linear(lstm_dim, lstm_dim), nn.SiLU(), nn.Linear(lstm_dim, 3 + 2, bias=False))
        init_lstm(self.lstm)

    def forward(
        self, z: torch.Tensor, actions: torch.Tensor, z_next: torch.Tensor | None = None, state: LSTMState | None = None
    ) -> tuple[torch.Tensor, torch.Tensor, LSTMState]:
        """z (B, T, C, H, W), actions (B, T)[, z_next (B, T, C, H, W)] -> reward logits (B, T, 3), end logits (B, T, 2), state."""
        b, t = actions.shape
        x = torch.cat([z, z_next], dim=2) if self.pair else z  # (B, T, C', H, W)
        cond = self.act_emb(actions if self.action_input else torch.zeros_like(actions)).flatten(0, 1)  # (B T, cond_dim)
        x = self.conv_in(x.flatten(0, 1))  # (B T, channels, H, W)
        for down, level in zip(self.downsamples, self.levels, strict=True):
            x = down(x)  # (B T, channels, H', W')
            for block in level:
                x = block(x, cond)
        for block in self.attention:
            x = block(x, cond)
        with float32_region(x):  # the recurrent state and the logits in float32 (jedi.models.precision)
            out, state = self.lstm(x.reshape(b, t, -1).float(), state)  # (B, T, lstm_dim)
            logits = self.head(out)  # (B, T, 5)
        return logits[..., :3], logits[..., 3:], state


def reward_class(reward: torch.Tensor) -> torch.Tensor:
    """Raw rewards -> class indices of sign(r) in {-1, 0, 1}: 0, 1, 2."""
    return reward.sign().long() + 1


def balanced_cross_entropy(logits: torch.Tensor, target: torch.Tensor, balance: float = 0.0) -> torch.Tensor:
    """Cross-entropy of logits (N, K) against classes (N,), each example weighted by its class's frequency in the
    batch to the power -`balance` (a weighted mean); 0: the plain mean (the paper's), 1: every class present counts
    as much as any other."""
    ce = nn.functional.cross_entropy(logits, target, reduction="none")  # (N,)
    if balance == 0.0 or target.numel() == 0:
        return ce.mean()
    return (class_weights(target, logits.shape[-1], balance) * ce).mean()


def class_weights(target: torch.Tensor, num_classes: int, balance: float) -> torch.Tensor:
    """Each example's weight in `balanced_cross_entropy` for classes target (N,), scaled to a mean of 1: (N,)."""
    counts = torch.bincount(target, minlength=num_classes).float()  # (K,)
    weight = (counts / target.numel()).clamp(min=1e-12).pow(-balance)[target]  # (N,)
    return weight * (target.numel() / weight.sum())


def reward_end_loss(
    reward_logits: torch.Tensor, end_logits: torch.Tensor, reward: torch.Tensor, terminated: torch.Tensor, mask: torch.Tensor,
    balance: float = 0.0,
) -> tuple[torch.Tensor, dict[str, float]]:
    """(loss, logs): cross-entropy of the reward class and of termination over the masked steps; logits (B, T, K).
    `balance` > 0 weights the rare classes (non-zero rewards, terminations) up: `balanced_cross_entropy`."""
    loss_reward = balanced_cross_entropy(reward_logits[mask], reward_class(reward[mask]), balance)
    loss_end = balanced_cross_entropy(end_logits[mask], terminated[mask].long(), balance)
    loss = loss_reward + loss_end
    return loss, {"loss_reward": loss_reward.item(), "loss_end": loss_end.item(), "loss": loss.item()}
