"""The one place the project overrides a private Lightning API (tests/test_lightning_private.py breaks if it moves).

`LightningCLI._parse_ckpt_path` (Lightning >= 2.5.5) reads `--ckpt_path`'s hyperparameters into the config between
`parse_arguments` and `before_instantiate_classes`; no public hook runs there. pyproject.toml bounds Lightning to
the tested minor versions.
"""

from __future__ import annotations

from argparse import ArgumentError
from pathlib import Path

from jedi.cli.parse_errors import error_line
from jedi.run.checkpoints import CheckpointError, load_checkpoint_file
from jedi.run.compatibility import check_ckpt_exists, check_compatible


class CheckpointHparamsErrors:
    """LightningCLI mixin: a missing or corrupt `--ckpt_path` file, a checkpoint of another game or dynamics plugin,
    or hyperparameters in it that the config's parser rejects, is a one-line CheckpointError naming the file,
    raised before anything is created."""

    def _parse_ckpt_path(self) -> None:
        """Check the checkpoint against the config (`check_compatible`), then let Lightning merge its hyperparameters."""
        subcommand = self.config.get("subcommand")
        cfg = self.config[subcommand] if subcommand else None
        path = cfg.get("ckpt_path") if cfg else None
        if subcommand == "fit":
            check_ckpt_exists(path)
        if path and Path(path).is_file():
            dynamics = cfg.model.get("dynamics")
            check_compatible(path, load_checkpoint_file(path), cfg.data.game, dynamics.class_path if dynamics else None)
        try:
            super()._parse_ckpt_path()
        except ArgumentError as e:
            raise CheckpointError(f"{path}: its hyperparameters do not fit the config: {error_line(str(e), [])}") from None
