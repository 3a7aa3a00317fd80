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


class CheckpointHparamsErrors:
    """LightningCLI mixin: a corrupt `--ckpt_path` file, or hyperparameters in it that the config's parser rejects,
    is a one-line CheckpointError naming the file."""

    def _parse_ckpt_path(self) -> None:
        """Read the checkpoint with `load_checkpoint_file` first, then let Lightning merge its hyperparameters."""
        subcommand = self.config.get("subcommand")
        path = self.config[subcommand].get("ckpt_path") if subcommand else None
        if path and Path(path).is_file():
            load_checkpoint_file(path)
        try:
            super()._parse_ckpt_path()
        except ArgumentError as e:
            raise CheckpointError(f"{path}: its hyperparameters do not fit the config: {error_line(str(e), [])}") from None
