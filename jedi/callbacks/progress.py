"""`ProgressLine`: one readable line per epoch (epoch, env steps / budget, returns, losses, time per epoch, ETA)."""

from __future__ import annotations

import sys
import time

import lightning as L

from jedi.callbacks.collector import find_collector

LOSSES = (("D", "world_model/loss"), ("R", "reward_end/loss"), ("AC", "actor_critic/loss"))


def format_duration(seconds: float) -> str:
    """1h02m, 3m05s or 12s."""
    seconds = int(round(seconds))
    if seconds >= 3600:
        return f"{seconds // 3600}h{seconds % 3600 // 60:02d}m"
    if seconds >= 60:
        return f"{seconds // 60}m{seconds % 60:02d}s"
    return f"{seconds}s"


class ProgressLine(L.Callback):
    """Prints `epoch 12/1000 | env 11,100/100,000 | return 3.0 | D 0.12 R 0.31 AC -0.02 | 41.2s/epoch | ETA 11h17m`."""

    def __init__(self, every_n_epochs: int = 1) -> None:
        self.every_n_epochs = every_n_epochs
        self._start = 0.0
        self._durations: list[float] = []

    def on_train_epoch_start(self, trainer: L.Trainer, pl_module: L.LightningModule) -> None:
        """Start the epoch's clock (collection included)."""
        self._start = time.perf_counter()

    def on_train_epoch_end(self, trainer: L.Trainer, pl_module: L.LightningModule) -> None:
        """Print the epoch's line."""
        elapsed = time.perf_counter() - self._start
        self._durations.append(elapsed)
        pl_module.log("time/epoch_s", elapsed, on_step=False, on_epoch=True)
        epoch = trainer.current_epoch + 1
        if epoch % self.every_n_epochs and epoch != trainer.max_epochs:
            return
        print(self.line(trainer, epoch, elapsed), file=sys.stdout, flush=True)

    def line(self, trainer: L.Trainer, epoch: int, elapsed: float) -> str:
        """The progress line for a finished epoch."""
        m = {k: float(v) for k, v in trainer.callback_metrics.items() if v.numel() == 1}
        parts = [f"epoch {epoch}/{trainer.max_epochs}"]
        collector = find_collector(trainer)
        if collector is not None:
            parts.append(f"env {collector.env_steps:,}/{collector.budget:,}")
        if "env/return" in m:
            parts.append(f"return {m['env/return']:.2f}")
        losses = " ".join(f"{name} {m[key]:.3f}" for name, key in LOSSES if key in m)
        if losses:
            parts.append(losses)
        recent = self._durations[1:][-10:] or self._durations  # the long first epoch would skew the mean
        per_epoch = sum(recent) / len(recent)
        parts.append(f"{elapsed:.1f}s/epoch")
        parts.append(f"ETA {format_duration(per_epoch * max(0, trainer.max_epochs - epoch))}")
        return " | ".join(parts)
