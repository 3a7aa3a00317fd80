"""`Progress`: inside each epoch, the phase, its update i/N and the env steps; after it, one summary line.

Inside the epoch it is Lightning's TQDM bar on a terminal, and a line every `every_s` seconds otherwise (a log
file, a Ray worker). After each epoch it prints `epoch 12/1000 | env 11,100/100,000 | return 3.0 | D 0.12 R 0.31
AC -0.02 | 41.2s/epoch | ETA 11h17m`.
"""

from __future__ import annotations

import sys
import time
from collections import defaultdict
from typing import Any, Literal

import lightning as L
import torch
from lightning.pytorch.callbacks import TQDMProgressBar

from jedi.training.collector import find_collector
from jedi.training.durations import format_duration

LOSSES = (("D", "dynamics/loss"), ("R", "reward_end/loss"), ("AC", "actor_critic/loss"))
PHASE_NAMES = {"dynamics": "D", "reward_end": "R", "actor_critic": "AC"}


def projected_epoch_s(update_s: dict[str, float], updates: dict[str, int], later_updates: dict[str, int],
                      other_s: float) -> float:
    """An epoch's seconds with `later_updates` per phase, from one epoch's time and count of updates per phase.

    Each phase's mean update time times its later count, plus the epoch's time outside updates (`other_s`:
    collection, checkpoint). After the first epoch, whose update counts are DIAMOND's longer ones, this is the
    only estimate of the later epochs' length.
    """
    return other_s + sum(update_s[name] / updates[name] * later_updates.get(name, 0) for name in update_s if updates[name])


def update_line(epoch: int, max_epochs: int, phase: str, done: int, total: int, env: str, loss: float | None,
                rate: float, eta_s: float) -> str:
    """`epoch 1/25 | D 450/1500 | env 500/2,900 | loss 0.213 | 4.1 updates/s | epoch ETA 6m12s`."""
    parts = [f"epoch {epoch}/{max_epochs}", f"{PHASE_NAMES.get(phase, phase)} {done}/{total}"]
    if env:
        parts.append(f"env {env}")
    if loss is not None:
        parts.append(f"loss {loss:.3f}")
    parts += [f"{rate:.1f} updates/s", f"epoch ETA {format_duration(eta_s)}"]
    return " | ".join(parts)


class Progress(TQDMProgressBar):
    """The run's progress: inside the epoch a TQDM bar (or a line every `every_s` seconds), after it a summary line.

    Args:
        every_n_epochs: print the summary line at the end of every this-many epochs.
        bar: `auto`: the TQDM bar when stdout is a terminal, timed lines otherwise; `tqdm`; `lines`; `off`: only
            the summary lines (what `trainer.enable_progress_bar: false` selects).
        every_s: seconds between two lines inside an epoch when `bar` gives lines.
    """

    def __init__(self, every_n_epochs: int = 1, bar: Literal["auto", "tqdm", "lines", "off"] = "auto",
                 every_s: float = 60.0) -> None:
        super().__init__(refresh_rate=1, leave=False)
        self.every_n_epochs = every_n_epochs
        self.bar = bar
        self.every_s = every_s
        self._start = 0.0
        self._durations: list[float] = []
        self._batch_start = 0.0
        self._last_line = 0.0
        self._loss: float | None = None
        self._update_s: dict[str, float] = defaultdict(float)  # this epoch's seconds per phase
        self._updates: dict[str, int] = defaultdict(int)  # this epoch's updates per phase

    @property
    def mode(self) -> str:
        """What shows inside an epoch: `tqdm`, `lines` or `off` (`auto` resolved against stdout)."""
        if self.bar == "auto":
            return "tqdm" if sys.stdout.isatty() else "lines"
        return self.bar

    @property
    def is_enabled(self) -> bool:
        """The TQDM bar is drawn only in `tqdm` mode (Lightning's own switch still applies)."""
        return super().is_enabled and self.mode == "tqdm"

    def on_train_epoch_start(self, trainer: L.Trainer, *args: Any) -> None:
        """Start the epoch's clock (collection included) and the bar."""
        super().on_train_epoch_start(trainer, *args)
        self._start = self._last_line = time.perf_counter()
        self._update_s.clear()
        self._updates.clear()

    def on_train_batch_start(self, trainer: L.Trainer, pl_module: L.LightningModule, batch: Any, batch_idx: int) -> None:
        """Start the update's clock."""
        self._batch_start = time.perf_counter()

    def on_train_batch_end(self, trainer: L.Trainer, pl_module: L.LightningModule, outputs: Any, batch: Any,
                           batch_idx: int) -> None:
        """Count the update in its phase; advance the bar, or print a line when `every_s` has passed."""
        now = time.perf_counter()
        phase = batch.get("phase", "") if isinstance(batch, dict) else ""
        self._update_s[phase] += now - self._batch_start
        self._updates[phase] += 1
        mode = self.mode
        if mode == "off":
            return
        done, total = self._phase_position(trainer, phase)
        loss = self._loss = _loss(outputs)
        if mode == "tqdm":
            self.train_progress_bar.set_description(f"epoch {trainer.current_epoch + 1} {PHASE_NAMES.get(phase, phase)} "
                                                    f"{done}/{total}")
            super().on_train_batch_end(trainer, pl_module, outputs, batch, batch_idx)
        elif now - self._last_line >= self.every_s:
            self._last_line = now
            updates = sum(self._updates.values())
            rate = updates / max(sum(self._update_s.values()), 1e-9)
            eta = (trainer.num_training_batches - updates) / max(rate, 1e-9)
            print(update_line(trainer.current_epoch + 1, trainer.max_epochs, phase, done, total, _env(trainer), loss,
                              rate, eta), file=sys.stdout, flush=True)

    def get_metrics(self, trainer: L.Trainer, pl_module: L.LightningModule) -> dict[str, Any]:
        """The bar's postfix: env steps / budget and the last update's loss."""
        env = _env(trainer)
        return ({"env": env} if env else {}) | ({"loss": f"{self._loss:.3f}"} if self._loss is not None else {})

    def on_train_epoch_end(self, trainer: L.Trainer, pl_module: L.LightningModule) -> None:
        """Log the epoch's time, its seconds in each phase's updates (and on CUDA the run's peak GPU memory so far);
        print the epoch's summary line."""
        super().on_train_epoch_end(trainer, pl_module)
        elapsed = time.perf_counter() - self._start
        self._durations.append(elapsed)
        pl_module.log("time/epoch_s", elapsed, on_step=False, on_epoch=True)
        for phase, seconds in self._update_s.items():
            if phase:
                pl_module.log(f"time/{phase}_s", seconds, on_step=False, on_epoch=True)
        if pl_module.device.type == "cuda":  # torch.cuda.max_memory_allocated: the peak of live tensors, in MiB
            peak = torch.cuda.max_memory_allocated(pl_module.device) / 2**20
            pl_module.log("memory/gpu_peak_mb", peak, on_step=False, on_epoch=True)
        epoch = trainer.current_epoch + 1
        if epoch % self.every_n_epochs and epoch != trainer.max_epochs:
            return
        self.print(self.line(trainer, epoch, elapsed), flush=True)

    def print(self, *args: Any, **kwargs: Any) -> None:
        """Print above the bar when it is drawn, else to stdout."""
        if self.mode == "tqdm":
            super().print(*args, **{k: v for k, v in kwargs.items() if k != "flush"})
        else:
            print(*args, file=sys.stdout, **kwargs)

    def line(self, trainer: L.Trainer, epoch: int, elapsed: float) -> str:
        """The summary line for a finished epoch."""
        m = {k: float(v) for k, v in trainer.callback_metrics.items() if v.numel() == 1}
        parts = [f"epoch {epoch}/{trainer.max_epochs}"]
        env = _env(trainer)
        if env:
            parts.append(f"env {env}")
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
        later epochs' counts (the datamodule's `phases`): the first epoch's own length would overstate every later
        one by about the ratio of the two update counts.
        """
        recent = self._durations[1:][-10:]
        if recent:
            return sum(recent) / len(recent)
        phases = getattr(trainer.datamodule, "phases", None)
        if trainer.current_epoch != 0 or not phases or not self._updates.keys() <= phases.keys():
            return elapsed
        later = {name: p.steps_per_epoch for name, p in phases.items()}
        return projected_epoch_s(self._update_s, self._updates, later, elapsed - sum(self._update_s.values()))

    def _phase_position(self, trainer: L.Trainer, phase: str) -> tuple[int, int]:
        """(updates of `phase` done this epoch, its updates this epoch)."""
        schedule = getattr(trainer.datamodule, "schedule", None)
        total = schedule().get(phase, 0) if callable(schedule) else 0
        return self._updates[phase], total


def _env(trainer: L.Trainer) -> str:
    """`11,100/100,000`: the run's env steps and budget ('' without a collector)."""
    collector = find_collector(trainer)
    return f"{collector.env_steps:,}/{collector.budget:,}" if collector is not None else ""


def _loss(outputs: Any) -> float | None:
    """The update's loss from `training_step`'s output, if it returned one."""
    if isinstance(outputs, dict) and "loss" in outputs:
        return float(outputs["loss"])
    return None
