"""`jedi fit` / `jedi evaluate`: LightningCLI over the Agent, the online replay DataModule and the run's callbacks."""

from __future__ import annotations

import os
import sys
import warnings
from pathlib import Path
from typing import Any

import torch
from lightning.pytorch.callbacks import ModelCheckpoint
from lightning.pytorch.cli import LightningArgumentParser, LightningCLI, SaveConfigCallback
from lightning.pytorch.loggers import CSVLogger, TensorBoardLogger

from jedi.agent.agent import Agent
from jedi.cli.trainer import JediTrainer
from jedi.datamodules.online import OnlineReplayDataModule
from jedi.datamodules.phases import PhaseError
from jedi.datamodules.replay import ReplayError
from jedi.games import UnknownGameError, num_actions
from jedi.run.checkpoints import AtomicCheckpointIO, CheckpointError, load_checkpoint_file
from jedi.run.configs import ConfigNotFoundError, resolve_config
from jedi.run.lock import RunLockedError, lock_run
from jedi.training.checkpoint import EpochCheckpoint
from jedi.training.collector import EnvCollector
from jedi.training.diagnostics import WorldModelDiagnostics
from jedi.training.evaluation import FinalEvaluation
from jedi.training.progress import ProgressLine

CONFIG_FILE = "config.yaml"
CONFIG_FLAGS = ("--config", "-c")


def seed_value(seed: Any) -> int:
    """The integer seed of `seed_everything` (0 when it is true/false rather than a number)."""
    return seed if isinstance(seed, int) and not isinstance(seed, bool) else 0


def set_cpu_threads() -> None:
    """Without CUDA, use every core this process may run on (Lightning leaves torch's thread count alone)."""
    if not torch.cuda.is_available():
        torch.set_num_threads(max(1, len(os.sched_getaffinity(0))))


class SaveRunConfig(SaveConfigCallback):
    """Writes the resolved config to `<run>/config.yaml` (overwritten on resume, so it is the last one used)."""

    def setup(self, trainer: JediTrainer, pl_module: Any, stage: str) -> None:
        """Save the config once, into the run directory."""
        if self.already_saved or not trainer.is_global_zero:
            return
        path = Path(trainer.default_root_dir) / self.config_filename
        path.parent.mkdir(parents=True, exist_ok=True)
        self.parser.save(self.config, str(path), skip_none=False, overwrite=True, multifile=self.multifile)
        self.already_saved = True


class JediCLI(LightningCLI):
    """The Agent fitted on the online replay, with the collector, checkpoints, progress line and final evaluation.

    Every run lives in `trainer.default_root_dir` (default `runs/<game>-seed<seed>`): config.yaml, checkpoints/,
    replay/, tensorboard/, csv/, scores.json.
    """

    @staticmethod
    def subcommands() -> dict[str, set[str]]:
        """fit and evaluate (the test protocol on a checkpoint)."""
        return {"fit": {"model", "train_dataloaders", "val_dataloaders", "datamodule"}, "evaluate": {"model", "datamodule"}}

    def add_arguments_to_parser(self, parser: LightningArgumentParser) -> None:
        """The run's callbacks as top-level keys, and the values derived from the game and the seed."""
        parser.add_lightning_class_args(EnvCollector, "collector")
        parser.add_lightning_class_args(EpochCheckpoint, "checkpoint")
        parser.add_lightning_class_args(ModelCheckpoint, "periodic_checkpoint")
        parser.add_lightning_class_args(ProgressLine, "progress")
        parser.add_lightning_class_args(WorldModelDiagnostics, "diagnostics")
        parser.add_lightning_class_args(FinalEvaluation, "evaluation")
        parser.set_defaults({
            "checkpoint.save_last": True, "checkpoint.save_top_k": 0, "checkpoint.every_n_epochs": 1,
            "periodic_checkpoint.save_top_k": -1, "periodic_checkpoint.every_n_epochs": 50,
            "periodic_checkpoint.filename": "epoch{epoch:04d}", "periodic_checkpoint.auto_insert_metric_name": False,
        })
        parser.link_arguments("seed_everything", "data.seed", compute_fn=seed_value)
        parser.link_arguments("seed_everything", "collector.seed", compute_fn=seed_value)
        parser.link_arguments("seed_everything", "diagnostics.seed", compute_fn=seed_value)
        parser.link_arguments("data.game", "collector.game")
        parser.link_arguments("data.env", "collector.env_kwargs")
        parser.link_arguments("data.game", "model.num_actions", compute_fn=num_actions)
        parser.link_arguments("data.game", "model.dynamics.init_args.num_actions", compute_fn=num_actions)

    def before_instantiate_classes(self) -> None:
        """Default run directory from the game and seed; checkpoints inside it; dataloaders reloaded every epoch.

        `fit` locks the run directory first: a second fit on it ends with a one-line error before touching it.
        """
        cfg = self.config[self.subcommand] if self.subcommand else self.config
        trainer = cfg.trainer
        if not trainer.default_root_dir:
            trainer.default_root_dir = f"runs/{cfg.data.game}-seed{seed_value(cfg.seed_everything)}"
        for key in ("checkpoint", "periodic_checkpoint"):
            if not cfg[key].dirpath:
                cfg[key].dirpath = str(Path(trainer.default_root_dir) / "checkpoints")
        trainer.reload_dataloaders_every_n_epochs = 1  # each epoch samples from the data collected at its start
        if self.subcommand == "fit":
            self.run_lock = lock_run(Path(trainer.default_root_dir))  # held until this process ends

    def _parse_ckpt_path(self) -> None:
        """Read a given checkpoint file with `load_checkpoint_file` first: a corrupt one is a one-line CheckpointError."""
        subcommand = self.config.get("subcommand")
        path = self.config[subcommand].get("ckpt_path") if subcommand else None
        if path and Path(path).is_file():
            load_checkpoint_file(path)
        super()._parse_ckpt_path()

    def _instantiate_trainer(self, config: dict[str, Any], callbacks: list[Any]) -> JediTrainer:
        """Default loggers (TensorBoard and CSV in the run directory) and atomic checkpoint files."""
        root = config["default_root_dir"]
        if config.get("logger") in (None, True):
            config["logger"] = [TensorBoardLogger(root, name="tensorboard", version=""),
                                CSVLogger(root, name="csv", version="")]
        if not config.get("plugins"):
            config["plugins"] = [AtomicCheckpointIO()]
        return super()._instantiate_trainer(config, callbacks)


def resolve_config_args(argv: list[str]) -> list[str]:
    """`argv` with each `--config NAME` (`-c NAME`, `--config=NAME`) that names a shipped config replaced by its path."""
    resolved = []
    for i, arg in enumerate(argv):
        flag, eq, value = arg.partition("=")
        if i and argv[i - 1] in CONFIG_FLAGS:
            arg = resolve_config(arg)
        elif eq and flag in CONFIG_FLAGS:
            arg = f"{flag}={resolve_config(value)}"
        resolved.append(arg)
    return resolved


def make_cli(argv: list[str], run: bool = True) -> JediCLI:
    """The CLI over `argv` (`run=False`: no subcommand, only the config parsed and the classes built)."""
    warnings.filterwarnings("ignore", message="LightningCLI's args parameter is intended")  # `jedi` passes its own argv
    return JediCLI(Agent, OnlineReplayDataModule, trainer_class=JediTrainer, save_config_callback=SaveRunConfig,
                   save_config_kwargs={"config_filename": CONFIG_FILE, "overwrite": True},
                   parser_kwargs={"parser_mode": "omegaconf"}, args=resolve_config_args(argv),
                   auto_configure_optimizers=False, run=run)


def main(argv: list[str]) -> int:
    """Run `jedi fit|evaluate ARGS`; a bad checkpoint, config, game, phase or replay, or a locked run: one-line error, exit 2."""
    set_cpu_threads()
    try:
        make_cli(argv)
    except ConfigNotFoundError as e:
        print(f"jedi: error: --config {e}", file=sys.stderr)
        return 2
    except (CheckpointError, PhaseError, ReplayError, RunLockedError, UnknownGameError) as e:
        print(f"jedi: error: {e}", file=sys.stderr)
        return 2
    return 0
