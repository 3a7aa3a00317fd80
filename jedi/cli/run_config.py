"""The values `jedi fit` / `jedi evaluate` derive before building anything: the run directory and what lives in it."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from jsonargparse import Namespace

TENSORBOARD = "lightning.pytorch.loggers.TensorBoardLogger"
CSV = "lightning.pytorch.loggers.CSVLogger"
CHECKPOINT_IO = "jedi.run.checkpoints.AtomicCheckpointIO"


def seed_value(seed: Any) -> int:
    """The integer seed of `seed_everything` (0 when it is true/false rather than a number)."""
    return seed if isinstance(seed, int) and not isinstance(seed, bool) else 0


def class_spec(class_path: str, **init_args: Any) -> Namespace:
    """A class as the parser holds a `class_path` value."""
    return Namespace(class_path=class_path, init_args=Namespace(**init_args))


def run_dir(cfg: Namespace) -> Path:
    """`trainer.default_root_dir`, by default `runs/<game>-seed<seed>`."""
    return Path(cfg.trainer.default_root_dir or f"runs/{cfg.data.game}-seed{seed_value(cfg.seed_everything)}")


def resolve_run_config(cfg: Namespace) -> None:
    """Fill in, where the config leaves them unset, what the run uses: its directory, checkpoints/ and replay/ in it,
    TensorBoard and CSV loggers in it, atomic checkpoint files; and dataloaders reloaded every epoch (each epoch
    samples from the data collected at its start).
    """
    root = run_dir(cfg)
    trainer = cfg.trainer
    trainer.default_root_dir = str(root)
    for key in ("checkpoint", "periodic_checkpoint"):
        cfg[key].dirpath = cfg[key].dirpath or str(root / "checkpoints")
    cfg.data.replay_dir = cfg.data.replay_dir or str(root / "replay")
    if trainer.logger in (None, True):
        trainer.logger = [class_spec(TENSORBOARD, save_dir=str(root), name="tensorboard", version=""),
                          class_spec(CSV, save_dir=str(root), name="csv", version="")]
    trainer.plugins = trainer.plugins or [class_spec(CHECKPOINT_IO)]
    trainer.reload_dataloaders_every_n_epochs = 1
