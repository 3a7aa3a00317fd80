"""`jedi fit` / `jedi evaluate`: LightningCLI over the Agent, the online replay DataModule and the run's callbacks."""

from __future__ import annotations

import errno
import sys
from argparse import ArgumentError
from pathlib import Path
from typing import Any

import torch
from jsonargparse import Namespace
from lightning.pytorch.callbacks import ModelCheckpoint
from lightning.pytorch.cli import LightningArgumentParser, LightningCLI, SaveConfigCallback

from jedi.agent.agent import Agent
from jedi.agent.compilation import CompileError
from jedi.cli.lightning_private import CheckpointHparamsErrors
from jedi.cli.parse_errors import ConfigError, error_line, parser_keys
from jedi.cli.print_config import print_config, split_print_config
from jedi.cli.quiet import quiet_lightning
from jedi.cli.run_config import OneDeviceError, WandbOptions, portable, resolve_run_config, seed_value
from jedi.cli.trainer import JediTrainer
from jedi.datamodules.online import OnlineReplayDataModule
from jedi.datamodules.phases import PhaseError, check_phases
from jedi.datamodules.replay import ReplayError
from jedi.datamodules.storage import StorageFullError
from jedi.games import UnknownGameError, num_actions
from jedi.run.checkpoints import CheckpointError, CheckpointWriteError, PeriodicCheckpoint
from jedi.run.configs import ConfigNotFoundError, resolve_config
from jedi.run.existing import ExistingRunError, clear_run, refuse_existing_run
from jedi.run.lock import RunLockedError, lock_run
from jedi.run.resources import cpu_threads, limit_gpu_memory
from jedi.training.collector import EnvCollector
from jedi.training.diagnostics import WorldModelDiagnostics
from jedi.training.estimate import CpuEstimate
from jedi.training.evaluation import Evaluation
from jedi.training.progress import Progress

CONFIG_FILE = "config.yaml"
DISK_ERRNOS = (errno.ENOSPC, errno.EDQUOT, errno.EFBIG, errno.EROFS)  # a write the disk refused: one line, exit 1
RESUME_HINT = " (the last checkpoint and its replay are intact: make room, then resume with --ckpt_path last)"
FRESH_HINT = " (no checkpoint was written yet: make room, then start the fit again)"  # a fit refused before its first
AGAIN_HINT = " (make room, then run it again)"  # jedi evaluate, which writes no checkpoint or replay
CONFIG_FLAGS = ("--config", "-c")
OVERWRITE_HELP = ("start a fresh run even where the run directory holds one, deleting its checkpoints, replay, logs and "
                  "scores first; without it such a fit is refused (resume with --ckpt_path last)")
SAVED_FIT_KEY_HELP = "a key of a run's saved fit config (config.yaml), accepted and ignored: an evaluation deletes nothing"


def set_cpu_threads() -> None:
    """Without CUDA, set torch's thread count to `cpu_threads()` (Lightning leaves it alone)."""
    if not torch.cuda.is_available():
        torch.set_num_threads(cpu_threads())


def disk_hint(command: str, run_root: Path | None) -> str:
    """What to do after a write the disk refused: resume a fit from its last.ckpt (a refused write leaves it and its
    replay as they were), start again a fit that wrote none yet, or run `jedi evaluate` again."""
    if command != "jedi fit":
        return AGAIN_HINT
    return RESUME_HINT if run_root is not None and (run_root / "checkpoints" / "last.ckpt").is_file() else FRESH_HINT


def resolve_checked_config(cfg: Namespace) -> None:
    """Fill in the run's values (`resolve_run_config`, which refuses more than one device) and check the phase names:
    what is rejected before the run directory is created."""
    resolve_run_config(cfg)
    if cfg.data.phases is not None:
        check_phases(cfg.data.phases)


class SaveRunConfig(SaveConfigCallback):
    """Writes the config to `<run>/config.yaml` (overwritten on resume, so it is the last one used), without the
    paths derived from the run directory (`portable`), so it can start another run elsewhere."""

    def setup(self, trainer: JediTrainer, pl_module: Any, stage: str) -> None:
        """Save the config once, into the run directory."""
        if self.already_saved or not trainer.is_global_zero:
            return
        path = Path(trainer.default_root_dir) / self.config_filename
        path.parent.mkdir(parents=True, exist_ok=True)
        self.parser.save(portable(self.config), str(path), skip_unset=False, overwrite=True, multifile=self.multifile)
        self.already_saved = True


def innermost_value_error(error: ValueError) -> str:
    """The message of the first ValueError in `error`'s chain (jsonargparse re-raises a refusal as "Does not validate
    against any of the Union subtypes"), on one line."""
    first, cause = error, error.__cause__ or error.__context__
    while cause is not None:
        if isinstance(cause, ValueError):
            first = cause
        cause = cause.__cause__ or cause.__context__
    return " ".join(str(first).split())


class JediCLI(CheckpointHparamsErrors, LightningCLI):
    """The Agent fitted on the online replay, with the collector, checkpoints, progress line and final evaluation.

    Every run lives in `trainer.default_root_dir` (default `runs/<game>-seed<seed>`): config.yaml, checkpoints/,
    replay/, tensorboard/, csv/, scores.json.
    """

    run_root: Path | None = None  # the fit's run directory, once its config is resolved

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        """LightningCLI's; a write the disk refused carries the run directory out (`run_root`), for `disk_hint`."""
        try:
            super().__init__(*args, **kwargs)
        except (CheckpointWriteError, StorageFullError, OSError) as e:
            e.run_root = self.run_root
            raise

    def instantiate_classes(self) -> None:
        """LightningCLI's; a value a config class or a model refuses (a plain ValueError as it is built) is a
        ConfigError of the innermost refusal's message, one line; the project's own errors (CompileError,
        PhaseError, ...: ValueError's subclasses) go on to `main` as they are."""
        try:
            super().instantiate_classes()
        except ValueError as e:
            if type(e) is not ValueError:
                raise
            raise ConfigError(f"invalid value: {innermost_value_error(e)}") from None

    @staticmethod
    def subcommands() -> dict[str, set[str]]:
        """fit and evaluate (the test protocol on a checkpoint)."""
        return {"fit": {"model", "train_dataloaders", "val_dataloaders", "datamodule"}, "evaluate": {"model", "datamodule"}}

    def setup_parser(self, add_subcommands: bool, main_kwargs: dict[str, Any], subparser_kwargs: dict[str, Any]) -> None:
        """LightningCLI's parsers plus the top-level keys no Trainer method takes: `jedi fit`'s `overwrite`, and in
        `jedi evaluate` the `overwrite` and `weights_only` a run's saved fit config holds, so that it parses there."""
        super().setup_parser(add_subcommands, main_kwargs, subparser_kwargs)
        if not add_subcommands:
            return
        self._subcommand_parsers["fit"].add_argument("--overwrite", type=bool, default=False, help=OVERWRITE_HELP)
        evaluate = self._subcommand_parsers["evaluate"]
        evaluate.add_argument("--overwrite", type=bool, default=False, help=SAVED_FIT_KEY_HELP)
        evaluate.add_argument("--weights_only", type=bool | None, default=None, help=SAVED_FIT_KEY_HELP)

    def add_arguments_to_parser(self, parser: LightningArgumentParser) -> None:
        """The run's callbacks as top-level keys, and the values derived from the game and the seed."""
        parser.add_lightning_class_args(EnvCollector, "collector")
        parser.add_lightning_class_args(ModelCheckpoint, "checkpoint")
        parser.add_lightning_class_args(PeriodicCheckpoint, "periodic_checkpoint")
        parser.add_lightning_class_args(Progress, "progress")
        parser.add_lightning_class_args(CpuEstimate, "cpu_estimate")  # after the bar: its line prints above it
        parser.add_lightning_class_args(WorldModelDiagnostics, "diagnostics")
        parser.add_lightning_class_args(Evaluation, "evaluation")
        parser.add_class_arguments(WandbOptions, "wandb")
        parser.set_defaults({
            # last.ckpt every epoch: the newest checkpoint (no monitor) kept under one name, which `--ckpt_path last` finds
            "checkpoint.filename": "last", "checkpoint.save_top_k": 1, "checkpoint.every_n_epochs": 1,
            "checkpoint.enable_version_counter": False,
            "periodic_checkpoint.save_top_k": -1, "periodic_checkpoint.every_n_epochs": 50,
            "periodic_checkpoint.filename": "epoch{epoch:04d}", "periodic_checkpoint.auto_insert_metric_name": False,
            "trainer.devices": 1,  # one device, not Lightning's "auto" (every GPU): `check_one_device`
        })
        parser.link_arguments("seed_everything", "data.seed", compute_fn=seed_value)
        parser.link_arguments("seed_everything", "collector.seed", compute_fn=seed_value)
        parser.link_arguments("seed_everything", "diagnostics.seed", compute_fn=seed_value)
        parser.link_arguments("data.game", "collector.game")
        parser.link_arguments("data.env", "collector.env_kwargs")
        parser.link_arguments("data.game", "model.num_actions", compute_fn=num_actions)
        parser.link_arguments("data.game", "model.dynamics.init_args.num_actions", compute_fn=num_actions)

    def parse_arguments(self, parser: LightningArgumentParser, args: list[str]) -> None:
        """Parse `args` (`--print_config` held back until the run's values are filled in); a rejected command line or
        config file is a one-line ConfigError, an unknown key with the closest known one as a did-you-mean."""
        args, self.print_config_options = split_print_config(list(args))
        try:
            super().parse_arguments(parser, args)
        except ArgumentError as e:
            command = self._subcommand_parsers.get(args[0]) if args and hasattr(self, "_subcommand_parsers") else None
            raise ConfigError(error_line(str(e), parser_keys(command or parser))) from None

    def before_instantiate_classes(self) -> None:
        """Fill in the run's values (`resolve_run_config`); print them for `--print_config`, else lock the run.

        `fit` locks the run directory first: a second fit on it ends with a one-line error before touching it. A fresh
        fit (no `--ckpt_path`) where the directory holds a run is refused, untouched, unless `--overwrite true`, which
        clears it once the lock is held.
        """
        cfg = self.config[self.subcommand] if self.subcommand else self.config
        resolve_checked_config(cfg)
        if self.print_config_options is not None:
            print_config(self._parser(self.subcommand), cfg, self.print_config_options)
        if self.subcommand == "fit":
            root = self.run_root = Path(cfg.trainer.default_root_dir)
            fresh = cfg.get("ckpt_path") is None
            if fresh and not cfg.get("overwrite"):
                refuse_existing_run(root, cfg.trainer.max_epochs, cfg.collector.budget)
            self.run_lock = lock_run(root)  # held until this process ends
            if fresh and cfg.get("overwrite"):
                clear_run(root)


PARSER_KWARGS = {"prog": "jedi", "parser_mode": "omegaconf", "exit_on_error": False, "allow_abbrev": False}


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
    """The CLI over `argv` (`run=False`: no subcommand, only the config parsed and the classes built).

    Options are never abbreviated (`--trainer.max_epoch` is an unknown key); parse errors raise ConfigError;
    `--config NAME` may name a shipped config (`resolve_config_args`).
    """
    subcommands = {name: dict(PARSER_KWARGS) for name in JediCLI.subcommands()}  # explicit, whatever jsonargparse passes on
    with quiet_lightning():
        return JediCLI(Agent, OnlineReplayDataModule, trainer_class=JediTrainer, save_config_callback=SaveRunConfig,
                       save_config_kwargs={"config_filename": CONFIG_FILE, "overwrite": True},
                       parser_kwargs=PARSER_KWARGS | subcommands, args=resolve_config_args(argv),
                       auto_configure_optimizers=False, run=run)


def main(argv: list[str]) -> int:
    """Run `jedi fit|evaluate ARGS`; bad keys and values, configs, checkpoints, games, phases, replays and a locked run
    end with a one-line error (a parse error adds a line pointing to --help) and exit status 2; a write the disk
    refuses (checkpoint, replay, logs) with one naming the file and exit status 1."""
    set_cpu_threads()
    command = f"jedi {argv[0] if argv else 'fit'}"
    try:
        limit_gpu_memory()
    except ValueError as e:
        print(f"{command}: error: {e}", file=sys.stderr)
        return 2
    try:
        make_cli(argv)
    except ConfigNotFoundError as e:
        print(f"{command}: error: --config {e}", file=sys.stderr)
        return 2
    except ConfigError as e:
        print(f"{command}: error: {e}\n{command} --help lists every key", file=sys.stderr)
        return 2
    except (CheckpointWriteError, StorageFullError) as e:
        print(f"{command}: error: {e}{disk_hint(command, getattr(e, 'run_root', None))}", file=sys.stderr)
        return 1
    except (CheckpointError, CompileError, ExistingRunError, OneDeviceError, PhaseError, ReplayError, RunLockedError,
            UnknownGameError) as e:
        print(f"{command}: error: {e}", file=sys.stderr)
        return 2
    except OSError as e:
        if e.errno not in DISK_ERRNOS:
            raise
        hint = disk_hint(command, getattr(e, "run_root", None))
        print(f"{command}: error: {e.filename or 'a run file'}: {e.strerror}{hint}", file=sys.stderr)
        return 1
    return 0
