"""The values `jedi fit` / `jedi evaluate` derive before building anything: the run directory and what lives in it."""

from __future__ import annotations

import importlib.util
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from jsonargparse import Namespace

from jedi.cli.parse_errors import ConfigError

TENSORBOARD = "lightning.pytorch.loggers.TensorBoardLogger"
CSV = "jedi.cli.lightning_private.ResumableCSVLogger"  # Lightning's CSVLogger, whose metrics.csv survives a resume
WANDB = "lightning.pytorch.loggers.WandbLogger"
CHECKPOINT_IO = "jedi.run.checkpoints.AtomicCheckpointIO"


@dataclass
class WandbOptions:
    """Weights & Biases logging beside TensorBoard and CSV (the `wandb` extra: `pip install "jedi-mbrl[wandb]"`).

    Args:
        enabled: also log to W&B; its files go to `<run>/wandb/`.
        project: the W&B project the run belongs to.
        offline: keep the run on disk only (`wandb sync <run>/wandb/offline-run-*` uploads it later); false: online.
    """

    enabled: bool = False
    project: str = "jedi-mbrl"
    offline: bool = True


def seed_value(seed: Any) -> int:
    """The integer seed of `seed_everything` (0 when it is true/false rather than a number)."""
    return seed if isinstance(seed, int) and not isinstance(seed, bool) else 0


def class_spec(class_path: str, **init_args: Any) -> Namespace:
    """A class as the parser holds a `class_path` value."""
    return Namespace(class_path=class_path, init_args=Namespace(**init_args))


def run_dir(cfg: Namespace) -> Path:
    """`trainer.default_root_dir`, by default `runs/<game>-seed<seed>`."""
    return Path(cfg.trainer.default_root_dir or f"runs/{cfg.data.game}-seed{seed_value(cfg.seed_everything)}")


class OneDeviceError(ValueError):
    """A trainer config that asks for more than one device, node or process."""


def device_count(devices: Any) -> int | None:
    """Devices a `trainer.devices` value asks for: its count, None for every one there is (`auto`, -1)."""
    if isinstance(devices, str):
        text = devices.strip()
        if text in ("auto", "-1"):
            return None
        return len([d for d in text.split(",") if d.strip()]) if "," in text else int(text) if text.isdigit() else None
    if isinstance(devices, (list, tuple)):
        return len(devices)
    return None if devices == -1 else int(devices)


def check_one_device(trainer: Namespace) -> None:
    """Refuse, in one line, any trainer that is not one process on one device: a run has one collector and one replay."""
    strategy, devices = trainer.get("strategy"), trainer.get("devices", 1)
    if device_count(devices) != 1 or trainer.get("num_nodes", 1) != 1 or strategy not in (None, "auto", "single_device"):
        given = f"--trainer.devices {devices}" if device_count(devices) != 1 else (
            f"--trainer.num_nodes {trainer.num_nodes}" if trainer.get("num_nodes", 1) != 1 else f"--trainer.strategy {strategy}")
        raise OneDeviceError(f"{given}: a run trains on one device (--trainer.devices 1, or [N] for GPU N), one collector "
                          "writing one replay; run several with `jedi ablate` instead")


def resolve_run_config(cfg: Namespace) -> None:
    """Fill in, where the config leaves them unset, what the run uses: its directory, checkpoints/ and replay/ in it,
    TensorBoard and CSV loggers in it, atomic checkpoint files; and dataloaders reloaded every epoch (each epoch
    samples from the data collected at its start). `trainer.enable_progress_bar: false` turns the progress display
    inside epochs off (`progress.bar: off`); Lightning's switch stays on for the `progress` callback's summary lines.
    """
    check_one_device(cfg.trainer)
    root = run_dir(cfg)
    trainer = cfg.trainer
    trainer.default_root_dir = str(root)
    wandb = cfg.get("wandb")
    if wandb is not None and wandb.enabled and importlib.util.find_spec("wandb") is None:
        raise ConfigError("wandb.enabled: the wandb package is not installed (pip install \"jedi-mbrl[wandb]\")")
    for key, value in derived_values(root, wandb).items():
        unset = cfg[key] in (None, True) if key == "trainer.logger" else not cfg[key]  # logger: true means the default
        if unset:
            cfg[key] = value
    trainer.reload_dataloaders_every_n_epochs = 1
    if trainer.enable_progress_bar is False and "progress" in cfg:
        cfg.progress.bar = "off"
    trainer.enable_progress_bar = True


def derived_values(root: Path, wandb: Namespace | None = None) -> dict[str, Any]:
    """What `resolve_run_config` fills in for a run in `root`, by dotted key (with `wandb.enabled`, a W&B logger)."""
    loggers = [class_spec(TENSORBOARD, save_dir=str(root), name="tensorboard", version=""),
               class_spec(CSV, save_dir=str(root), name="csv", version="")]
    if wandb is not None and wandb.enabled:
        loggers.append(class_spec(WANDB, save_dir=str(root), name=root.name, project=wandb.project, offline=wandb.offline))
    return {"checkpoint.dirpath": str(root / "checkpoints"), "periodic_checkpoint.dirpath": str(root / "checkpoints"),
            "data.replay_dir": str(root / "replay"), "trainer.logger": loggers,
            "trainer.plugins": [class_spec(CHECKPOINT_IO)]}


def portable(cfg: Namespace) -> Namespace:
    """A copy of a resolved config without the values derived from its run directory, and with `overwrite` false: a
    run's `config.yaml`, which reused with another `trainer.default_root_dir` derives them for that directory instead
    of writing into this one, and never deletes a run."""
    out = cfg.clone()
    for key, value in derived_values(Path(out.trainer.default_root_dir), out.get("wandb")).items():
        if out[key] == value:
            out[key] = None
    if out.get("overwrite"):
        out.overwrite = False  # the saved config never deletes a run when it is used again
    return out
