"""The `WorldModel` LightningModule: a dynamics plugin and the reward/termination model R, each with its optimizer."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import lightning as L
import torch
from torchmetrics.classification import BinaryF1Score, MulticlassF1Score, MulticlassRecall

from jedi.agent.optim import Optim, OptimConfig, component_optimizer
from jedi.models.dynamics import Dynamics
from jedi.models.reward_end import RewardEndModel, class_weights, reward_class, reward_end_loss

REWARD_CLASSES = ("negative", "zero", "positive")  # reward_class's 0, 1, 2


@dataclass
class RewardEndConfig:
    """R's architecture: res blocks [2,2,2,2] x 32 channels, two attention blocks, conditioning 128, LSTM 512."""

    channels: int = 32
    depths: tuple[int, ...] = (2, 2, 2, 2)
    cond_dim: int = 128
    lstm_dim: int = 512
    pair: bool = False  # True: DIAMOND's (z_t, z_{t+1}) input instead of the paper's z_t
    downsample: bool = False  # True: halve the resolution between levels (DIAMOND's pixel R)
    attention: bool = True  # two self-attention residual blocks at the end (DIAMOND's R, kept by the paper)
    # False: R does not read the step's action (with `pair`, R(z_t, z_t+1)): an imagined reward is then what D's
    # outcome shows, never R's prior for the action where D's outcome is unclear (docs/atari_cpu.md); True: DIAMOND's
    action_input: bool = True
    # fraction of each R batch whose states after the first num_conditioning are D's open-loop imagination under the
    # segment's actions instead of E's latents (no gradient into D): R learns to read the states imagination feeds
    # it, as MuZero trains its reward head on unrolled states; 0: R reads E's latents only (the paper's)
    imagined_fraction: float = 0.0
    # weight of each example in R's two cross-entropies: its class's frequency in the batch to the power -balance, so
    # rare rewards and terminations are learnt sooner (0.5: a class 100x rarer weighs 10x more); 0: the paper's mean
    balance: float = 0.0
    # True: imagination samples R's reward and end classes from its logits less log w_c, w_c the mean weight
    # `balance` gave class c in R's batches so far (logit adjustment, Menon et al. 2021): R's probabilities as if
    # trained on the plain mean, where the weighted ones fire the rare classes up to 1/f_c^balance times too often
    calibrate: bool = False


def dynamics_optim_default() -> OptimConfig:
    """D's optimizer: warm-up 1000 steps, grad-norm clip 1.0."""
    return OptimConfig(warmup_steps=1000, max_grad_norm=1.0)


@dataclass
class WorldModelOptim:
    """The optimizers of D(+E) and R(+E)."""

    dynamics: OptimConfig = field(default_factory=dynamics_optim_default)
    reward_end: OptimConfig = field(default_factory=OptimConfig)


class WorldModel(L.LightningModule):
    """Dynamics (with its encoder) and R: `dynamics_loss` and `reward_end_loss` return (loss, logs) on a batch."""

    def __init__(
        self,
        dynamics: Dynamics,
        num_actions: int,
        reward_end: RewardEndConfig | None = None,
        optim: WorldModelOptim | None = None,
    ) -> None:
        super().__init__()
        self.dynamics = dynamics
        self.num_actions = num_actions
        cfg = reward_end or RewardEndConfig()
        self.reward_end = RewardEndModel(num_actions, dynamics.state_shape, cfg.channels, tuple(cfg.depths), cfg.cond_dim,
                                         cfg.lstm_dim, cfg.pair, cfg.downsample, cfg.attention, cfg.action_input)
        if not 0.0 <= cfg.imagined_fraction <= 1.0:
            raise ValueError(f"model.reward_end.imagined_fraction is a fraction of the batch, got {cfg.imagined_fraction}")
        if cfg.balance < 0:
            raise ValueError(f"model.reward_end.balance is an exponent >= 0, got {cfg.balance}")
        self.imagined_fraction = cfg.imagined_fraction
        self.balance = cfg.balance
        self.calibrate = cfg.calibrate
        if cfg.calibrate:  # per class of the reward and of the end: (summed weight, examples) over R's batches
            self.register_buffer("reward_weights", torch.zeros(2, 3, dtype=torch.float64))
            self.register_buffer("end_weights", torch.zeros(2, 2, dtype=torch.float64))
        self.optim = optim or WorldModelOptim()
        # R on its training batches over an epoch (`reward_end_metrics`); torchmetrics states are not checkpointed
        self.reward_recall = MulticlassRecall(3, average="none")
        self.reward_f1 = MulticlassF1Score(3, average="macro")
        self.end_f1 = BinaryF1Score()

    def encode(self, obs: torch.Tensor, mask: torch.Tensor | None = None) -> torch.Tensor:
        """uint8 frames (B, L, 3, H, W) -> states (B, L, *state_shape); padding (mask (B, L) false) as gray frames."""
        return self.dynamics.encode(obs, mask)

    def step(self, states: torch.Tensor, actions: torch.Tensor, r_state: Any = None,
             generator: torch.Generator | None = None) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, Any]:
        """One imagined step from states (B, n, *S) and their actions (B, n), the last one a_t taken at z_t:
        (z_next (B, *S), R's reward logits (B, 3), end logits (B, 2), R's next recurrent state)."""
        z_next = self.dynamics.imagine_step(states, actions, generator)  # (B, *S)
        return z_next, *self.read_step(states[:, -1], actions[:, -1], z_next, r_state)

    def read_step(self, z_t: torch.Tensor, a_t: torch.Tensor, z_next: torch.Tensor,
                  r_state: Any = None) -> tuple[torch.Tensor, torch.Tensor, Any]:
        """R's reading of one step z_t (B, *S), a_t (B,) -> z_next (B, *S), as imagination samples it: (reward logits
        (B, 3), end logits (B, 2), R's next recurrent state); z_next is read only by the pair R."""
        nxt = z_next[:, None] if self.reward_end.pair else None
        reward_logits, end_logits, r_state = self.reward_end(z_t[:, None], a_t[:, None], nxt, r_state)  # (B, 1, 3), (B, 1, 2)
        reward_logits, end_logits = reward_logits[:, 0], end_logits[:, 0]  # (B, 3), (B, 2)
        if self.calibrate:
            reward_logits = reward_logits - log_mean_weights(self.reward_weights).to(reward_logits)  # (B, 3)
            end_logits = end_logits - log_mean_weights(self.end_weights).to(end_logits)  # (B, 2)
        return reward_logits, end_logits, r_state

    def dynamics_loss(self, batch: dict[str, Any]) -> tuple[torch.Tensor, dict[str, float]]:
        """(loss, logs) of the dynamics model on a world-model batch."""
        return self.dynamics.loss(batch)

    def reward_end_loss(self, batch: dict[str, Any]) -> tuple[torch.Tensor, dict[str, float]]:
        """(loss, logs) of R on a reward/end batch; E's states carry gradient into the encoder (`imagined_rows`)."""
        states = self.imagined_rows(self.encode(batch["obs"], batch["mask_obs"]), batch["action"])  # (B, L, *S)
        mask = batch["mask_step"]
        if self.reward_end.pair:
            rew, end, _ = self.reward_end(states[:, :-1], batch["action"][:, :-1], states[:, 1:])
            return self.scored(rew, end, batch["reward"][:, :-1], batch["terminated"][:, :-1], mask[:, :-1])
        rew, end, _ = self.reward_end(states, batch["action"])  # (B, L, 3), (B, L, 2)
        return self.scored(rew, end, batch["reward"], batch["terminated"], mask)

    def imagined_rows(self, states: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
        """states (B, L, *S) with the last `imagined_fraction` of the rows, after their first num_conditioning states,
        replaced by D's open-loop imagination under `actions` (B, L), without gradient."""
        m = round(self.imagined_fraction * states.shape[0])
        k = self.dynamics.num_conditioning
        if m == 0 or states.shape[1] <= k:
            return states
        with torch.no_grad():
            imagined = self.dynamics.imagine_open_loop(states[-m:].detach(), actions[-m:])  # (m, L, *S)
        rows = torch.cat([states[-m:, :k], imagined[:, k:]], dim=1)  # (m, L, *S): real context, then imagination
        return torch.cat([states[:-m], rows], dim=0)

    def scored(self, rew: torch.Tensor, end: torch.Tensor, reward: torch.Tensor, terminated: torch.Tensor,
               mask: torch.Tensor) -> tuple[torch.Tensor, dict[str, float]]:
        """`reward_end_loss` on logits rew (B, T, 3), end (B, T, 2), its predictions added to the epoch's metrics."""
        with torch.no_grad():
            target = reward_class(reward[mask])  # (N,)
            predicted = rew[mask].argmax(-1)  # (N,)
            self.reward_recall.update(predicted, target)
            self.reward_f1.update(predicted, target)
            self.end_f1.update(end[mask].argmax(-1), terminated[mask].long())
            if self.calibrate and target.numel():
                add_weights(self.reward_weights, target, self.balance)
                add_weights(self.end_weights, terminated[mask].long(), self.balance)
        return reward_end_loss(rew, end, reward, terminated, mask, self.balance)

    def reward_end_metrics(self) -> dict[str, float]:
        """R's reward recall per class, macro F1 and termination F1 over the batches since the last call; then reset."""
        if not self.end_f1.update_called:
            return {}
        recall = self.reward_recall.compute()  # (3,), NaN-free: a class without examples scores 0
        logs = {f"reward_recall_{name}": float(r) for name, r in zip(REWARD_CLASSES, recall, strict=True)}
        logs |= {"reward_f1": float(self.reward_f1.compute()), "end_f1": float(self.end_f1.compute())}
        for metric in (self.reward_recall, self.reward_f1, self.end_f1):
            metric.reset()
        return logs

    def make_optimizers(self) -> dict[str, Optim]:
        """{"dynamics": D(+E), "reward_end": R(+E)}; E sits in both at the dynamics' encoder lr scale."""
        encoder, scale = self.dynamics.encoder_parameters(), self.dynamics.encoder_lr_scale
        return {
            "dynamics": component_optimizer(self, self.dynamics.model_parameters(), self.optim.dynamics, encoder, scale),
            "reward_end": component_optimizer(self, self.reward_end.parameters(), self.optim.reward_end, encoder, scale),
        }


def add_weights(stats: torch.Tensor, target: torch.Tensor, balance: float) -> None:
    """Add one batch's classes target (N,) to stats (2, K): each class's summed `class_weights` and its examples."""
    k = stats.shape[1]
    weight = class_weights(target, k, balance).double()  # (N,)
    stats[0] += torch.bincount(target, weights=weight, minlength=k)
    stats[1] += torch.bincount(target, minlength=k).double()


def log_mean_weights(stats: torch.Tensor) -> torch.Tensor:
    """log of each class's mean weight so far from stats (2, K); 0 for a class not seen yet: (K,)."""
    seen = stats[1] > 0  # (K,)
    return torch.where(seen, stats[0].log() - stats[1].clamp(min=1).log(), torch.zeros_like(stats[0]))
