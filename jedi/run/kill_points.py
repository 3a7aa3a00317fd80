"""Kill points: a run that SIGKILLs itself inside a checkpoint write or a replay append (the kill soak's faults).

Added to a `jedi fit` command line as
`--trainer.plugins '[{"class_path": "jedi.run.kill_points.KillInCheckpointWrite", "init_args": {"at_save": 2}}]'` or
`--trainer.callbacks '[{"class_path": "jedi.run.kill_points.KillInReplayAppend", "init_args": {"at_step": 57}}]'`
(python -m tools.faults.kill_soak does).
They stand in for a power cut at the worst moment; the code they interrupt is the project's own.
"""

from __future__ import annotations

import io
import os
import signal
from pathlib import Path
from typing import Any

import lightning as L
import numpy as np
import torch

from jedi.run.checkpoints import AtomicCheckpointIO


def kill_now() -> None:
    """SIGKILL this process: no handler, no flush, no cleanup."""
    os.kill(os.getpid(), signal.SIGKILL)


class KillInCheckpointWrite(AtomicCheckpointIO):
    """The run's checkpoint writer, except that save number `at_save` (1-based) writes half of the checkpoint into
    the temporary file `AtomicCheckpointIO` writes, then kills the process before the rename."""

    def __init__(self, at_save: int) -> None:
        super().__init__()
        self.at_save, self.saves = at_save, 0

    def save_checkpoint(self, checkpoint: dict[str, Any], path: str | Path, storage_options: Any = None) -> None:
        """Save as usual, or half-write the temporary file and die."""
        self.saves += 1
        if self.saves != self.at_save:
            super().save_checkpoint(checkpoint, path, storage_options)
            return
        buffer = io.BytesIO()
        torch.save(checkpoint, buffer)
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        with path.with_name(f".{path.name}.tmp-{os.getpid()}").open("wb") as f:
            f.write(buffer.getvalue()[: len(buffer.getvalue()) // 2])
            f.flush()
            os.fsync(f.fileno())
        kill_now()


class KillInReplayAppend(L.Callback):
    """Kills the process inside the replay append of env step `at_step` (1-based): the step's action, reward and
    flags are written, its frame half written (garbage), the replay's length not yet advanced."""

    def __init__(self, at_step: int) -> None:
        self.at_step = at_step

    def on_train_start(self, trainer: L.Trainer, pl_module: L.LightningModule) -> None:
        """Wrap the replay's `add_step` (the collector has not stepped the env yet)."""
        replay = trainer.datamodule.replay
        add_step, write_frames = replay.add_step, replay.frames.write

        def half_a_frame_then_die(start: int, values: np.ndarray) -> None:
            half = values.copy()
            half.reshape(-1)[half.size // 2:] = 255
            write_frames(start, half)
            replay.frames.flush()
            kill_now()

        def add_step_or_die(*args: Any) -> None:
            if replay.n_steps + 1 == self.at_step:
                replay.frames.write = half_a_frame_then_die  # add_step writes the step's fields, then its frame
            add_step(*args)

        replay.add_step = add_step_or_die
