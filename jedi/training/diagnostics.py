"""`WorldModelDiagnostics`: every few epochs, the world model open loop on real replay segments, logged as `diagnostics/*`."""

from __future__ import annotations

import time
from typing import Any

import lightning as L
import numpy as np
import torch

from jedi.agent.open_loop import flat_logs, open_loop_report, open_loop_segments


class WorldModelDiagnostics(L.Callback):
    """At the end of every `every_n_epochs`-th epoch, `segments` real segments imagined `steps` steps open loop.

    Logged (TensorBoard and CSV, beside the losses): `diagnostics/latent_error_step{k}` (imagined step k's squared
    error as a fraction of the real states' variance), R's `reward_accuracy`, `end_accuracy`, `no_end_accuracy`
    and `predicted_return` on the encoded real states (`_real`) and on the imagined ones (`_imagined`),
    `true_return`, and the callback's own cost as `time/diagnostics_s`. It draws from its own generators, seeded
    by `seed` and the epoch, and changes nothing that is trained: a run with it learns exactly what the run
    without it learns. `every_n_epochs: 0` turns it off.

    Args:
        every_n_epochs: measure at the end of every this-many epochs (0: never).
        segments: real replay segments imagined open loop per measurement.
        steps: imagined steps per segment.
        seed: seed of the segment choice and of the imagination's noise (`jedi fit` sets it from `seed_everything`).
    """

    def __init__(self, every_n_epochs: int = 1, segments: int = 32, steps: int = 6, seed: int = 0) -> None:
        if every_n_epochs < 0 or segments < 1 or steps < 1:
            raise ValueError(f"diagnostics: every_n_epochs >= 0, segments >= 1 and steps >= 1; got "
                             f"{every_n_epochs}, {segments}, {steps}")
        self.every_n_epochs = every_n_epochs
        self.segments = segments
        self.steps = steps
        self.seed = seed

    def on_train_epoch_end(self, trainer: L.Trainer, pl_module: L.LightningModule) -> None:
        """Measure the world model on this epoch's replay and log the result."""
        epoch = trainer.current_epoch
        if not self.every_n_epochs or (epoch + 1) % self.every_n_epochs:
            return
        start = time.perf_counter()
        logs = self.measure(pl_module, trainer.datamodule.replay, epoch)
        if logs:
            logs["time/diagnostics_s"] = time.perf_counter() - start
            pl_module.log_dict(logs, on_step=False, on_epoch=True, batch_size=1)

    def measure(self, pl_module: Any, replay: Any, epoch: int) -> dict[str, float]:
        """The flat `diagnostics/*` logs for one epoch ({} when no episode is long enough yet)."""
        world_model = pl_module.world_model
        length = world_model.dynamics.num_conditioning + self.steps
        seg = open_loop_segments(replay, np.random.default_rng([self.seed, epoch]), self.segments, length)
        if seg is None:
            return {}
        seg = {key: value.to(pl_module.device) for key, value in seg.items()}
        generator = torch.Generator(pl_module.device).manual_seed(self.seed * 1_000_003 + epoch)
        was_training = world_model.training
        world_model.eval()
        try:
            return flat_logs(open_loop_report(world_model, seg, generator))
        finally:
            world_model.train(was_training)
