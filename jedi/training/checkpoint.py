"""`EpochCheckpoint`: Lightning's ModelCheckpoint, but `last.ckpt` is written every epoch even with save_top_k=0."""

from __future__ import annotations

import lightning as L
from lightning.pytorch.callbacks import ModelCheckpoint


class EpochCheckpoint(ModelCheckpoint):
    """With `save_top_k=0` and `save_last=True`, writes only `last.ckpt`, at the end of every `every_n_epochs`-th epoch.

    (Lightning's ModelCheckpoint writes `last.ckpt` only when it also wrote a top-k checkpoint.) It stays a
    ModelCheckpoint, so `--ckpt_path last` finds the file.
    """

    def on_train_epoch_end(self, trainer: L.Trainer, pl_module: L.LightningModule) -> None:
        """Save last.ckpt (atomically, through the trainer's CheckpointIO)."""
        if self.save_top_k != 0 or not self.save_last:
            super().on_train_epoch_end(trainer, pl_module)
            return
        due = self._every_n_epochs >= 1 and (trainer.current_epoch + 1) % self._every_n_epochs == 0
        if due and not self._should_skip_saving_checkpoint(trainer) and self._should_save_on_train_epoch_end(trainer):
            self._save_last_checkpoint(trainer, self._monitor_candidates(trainer))
