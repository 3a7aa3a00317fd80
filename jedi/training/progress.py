"""`ProgressLine`: one readable line per epoch (epoch, env steps / budget, returns, losses, time per epoch, ETA)."""

from __future__ import annotations

import sys
import time
from collections import defaultdict
from typing import Any

import lightning as L

from jedi.training.collector import find_collector

LOSSES = (("D", "dynamics/loss"), ("R", "reward_end/loss"), ("AC", "actor_critic/loss"))


def format_duration(seconds: float) -> str:
    """1h02m, 3m05s or 12s."""
    seconds = int(round(seconds))
    if seconds >= 3600:
        return f"{seconds // 3600}h{seconds % 3600 // 60:02d}m"
    if seconds >= 60:
        return f"{seconds // 60}m{seconds % 60:02d}s"
    return f"{seconds}s"


def projected_epoch_s(update_s: dict[str, float], updates: dict[str, int], later_updates: dict[str, int],
                      other_s: float) -> float:
    """An epoch's seconds with `later_updates` per phase, from one epoch's time and count of updates per phase.

    Each phase's mean update time times its later count, plus the epoch's time outside updates (`other_s`:
    collection, checkpoint). After the first epoch, whose update counts are DIAMOND's longer ones, this is the
    only estimate of the later epochs' length.
    """
    return other_s + sum(update_s[name] / updates[name] * later_updates.get(name, 0) for name in update_s if updates[name])


class ProgressLine(L.Callback):
    """Prints `epoch 12/1000 | env 11,100/100,000 | return 3.0 | D 0.12 R 0.31 AC -0.02 | 41.2s/epoch | ETA 11h17m`.

    Args:
        every_n_epochs: print the line at the end of every this-many epochs.
    """

    def __init__(self, every_n_epochs: int = 1) -> None:
        self.every_n_epochs = every_n_epochs
        self._start = 0.0
        self._durations: list[float] = []
        self._batch_start = 0.0
        self._update_s: dict[str, float] = defaultdict(float)  # this epoch's seconds per phase
        self._updates: dict[str, int] = defaultdict(int)  # this epoch's updates per phase

    def on_train_epoch_start(self, trainer: L.Trainer, pl_module: L.LightningModule) -> None:
        """Start the epoch's clock (collection included)."""
        self._start = time.perf_counter()
        self._update_s.clear()
        self._updates.clear()

    def on_train_batch_start(self, trainer: L.Trainer, pl_module: L.LightningModule, batch: Any, batch_idx: int) -> None:
        """Start the update's clock."""
        self._batch_start = time.perf_counter()

    def on_train_batch_end(self, trainer: L.Trainer, pl_module: L.LightningModule, outputs: Any, batch: Any,
                           batch_idx: int) -> None:
        """Add the update's time to its phase's."""
        phase = batch.get("phase", "") if isinstance(batch, dict) else ""
        self._update_s[phase] += time.perf_counter() - self._batch_start
        self._updates[phase] += 1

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
        parts.append(f"{elapsed:.1f}s/epoch")
        parts.append(f"ETA {format_duration(self.per_epoch_s(trainer, elapsed) * max(0, trainer.max_epochs - epoch))}")
        return " | ".join(parts)

    def per_epoch_s(self, trainer: L.Trainer, elapsed: float) -> float:
        """The expected length of the epochs to come: the mean of the last 10 after the run's first epoch.

        Right after the run's first epoch, whose update counts are longer, it is projected per phase to the
        later epochs' counts (the datamodule's `phases`); the first epoch alone overstates it 14x on Catch.
        """
        recent = self._durations[1:][-10:]
        if recent:
            return sum(recent) / len(recent)
        phases = getattr(trainer.datamodule, "phases", None)
        if trainer.current_epoch != 0 or not phases or not self._updates.keys() <= phases.keys():
            return elapsed
        later = {name: p.steps_per_epoch for name, p in phases.items()}
        return projected_epoch_s(self._update_s, self._updates, later, elapsed - sum(self._update_s.values()))
