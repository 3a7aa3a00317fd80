"""Checkpoint files written atomically and read with `weights_only=True`, with clear errors."""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

import torch
from lightning.pytorch.callbacks import ModelCheckpoint
from lightning.pytorch.plugins import TorchCheckpointIO


def checkpoint_path(run_dir: Path, ckpt: str) -> Path:
    """A run's checkpoint by name (`last`, `epoch0010`, `.ckpt` optional) in `<run>/checkpoints/`; a value with a
    directory part, or a file that exists, is a path as given."""
    given = Path(ckpt)
    if len(given.parts) > 1 or given.is_file():
        return given
    return Path(run_dir) / "checkpoints" / f"{ckpt.removesuffix('.ckpt')}.ckpt"


class PeriodicCheckpoint(ModelCheckpoint):
    """The `epochNNNN.ckpt` files kept every `every_n_epochs`: a ModelCheckpoint whose checkpointed state has its own
    key (the class name), so it may run beside the `last.ckpt` one even with the same settings (every epoch).

    Epochs are counted from 1 in its file names, as the progress lines count them: `epoch0050.ckpt` is the
    checkpoint written after the 50th epoch (Lightning's `current_epoch` is 49 then).
    """

    def format_checkpoint_name(self, metrics: dict[str, torch.Tensor], filename: str | None = None, ver: int | None = None,
                               prefix: str | None = None) -> str:
        """The file name with `{epoch}` the 1-based number of the epoch just finished."""
        metrics = dict(metrics)
        if "epoch" in metrics:
            metrics["epoch"] = metrics["epoch"] + 1
        return super().format_checkpoint_name(metrics, filename, ver, prefix)


class CheckpointError(RuntimeError):
    """A checkpoint that is missing or cannot be read; the message names the file."""


class CheckpointWriteError(CheckpointError):
    """A checkpoint that could not be written (full disk, quota, file-size limit, read-only directory)."""


class AtomicCheckpointIO(TorchCheckpointIO):
    """Writes `path.tmp` in the target's directory, fsyncs and renames, so a crash mid-save never leaves a
    truncated checkpoint (Lightning's default moves a temp file from /tmp, which is a copy across filesystems);
    the temp files of earlier fits killed mid-save are removed (the run's lock makes this fit the only writer);
    loads only with `weights_only=True`."""

    def save_checkpoint(self, checkpoint: dict[str, Any], path: str | Path, storage_options: Any = None) -> None:
        """Save `checkpoint` to `path` atomically."""
        path = Path(path)
        tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            with tmp.open("wb") as f:
                torch.save(checkpoint, f)
                f.flush()
                os.fsync(f.fileno())
            os.replace(tmp, path)
            for stale in path.parent.glob(f".{path.name}.tmp-*"):  # a killed fit's half-written checkpoint
                stale.unlink(missing_ok=True)
        except (OSError, RuntimeError) as e:  # torch.save raises a RuntimeError while handling the file's OSError
            error = e if isinstance(e, OSError) else e.__context__
            if not isinstance(error, OSError):
                raise
            kept = "; the previous one is unchanged" if path.is_file() else ""  # replaced only once the new one is whole
            raise CheckpointWriteError(f"{path}: cannot write the checkpoint ({error.strerror or error}){kept}") from None
        finally:
            tmp.unlink(missing_ok=True)
        directory = os.open(path.parent, os.O_RDONLY)
        try:
            os.fsync(directory)
        finally:
            os.close(directory)

    def load_checkpoint(
        self, path: str | Path, map_location: Callable | str | torch.device | None = None, weights_only: bool | None = None
    ) -> dict[str, Any]:
        """Load a checkpoint with `weights_only=True` (whatever is asked); a missing or corrupt file raises CheckpointError."""
        return load_checkpoint_file(path, map_location)


def load_checkpoint_file(path: str | Path, map_location: Callable | str | torch.device | None = None) -> dict[str, Any]:
    """`torch.load(path, weights_only=True)`, or a CheckpointError saying what is wrong with the file."""
    path = Path(path)
    if not path.is_file():
        raise CheckpointError(f"{path}: no such checkpoint file")
    try:
        return torch.load(path, map_location=map_location or "cpu", weights_only=True)
    except Exception as e:  # corrupt bytes surface as any of a dozen exception types from the unpickler
        reason = (str(e).split(". ")[0] if str(e) else type(e).__name__)[:160]
        raise CheckpointError(f"{path}: not a readable checkpoint ({reason})") from None
