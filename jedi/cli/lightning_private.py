"""The one place the project overrides private Lightning APIs (tests/test_checkpoint_files.py and
tests/test_csv_resume.py break if they move).

- `LightningCLI._parse_ckpt_path` (Lightning >= 2.5.5) reads `--ckpt_path`'s hyperparameters into the config
  between `parse_arguments` and `before_instantiate_classes`; no public hook runs there. It does so only for a path
  to a file (not for `last`), and then the checkpoint's model values replace the command line's: jedi says which.
- The CSV logger's writer deletes an existing `metrics.csv` when it starts (`_check_log_dir_exists`), so a resumed
  run would lose every earlier epoch's row; `ResumableCSVLogger` continues the file instead.

pyproject.toml bounds Lightning to the tested minor versions.
"""

from __future__ import annotations

import csv
import sys
from argparse import ArgumentError
from typing import Any

from lightning.pytorch.loggers import CSVLogger
from lightning.pytorch.loggers.csv_logs import ExperimentWriter

from jedi.cli.parse_errors import error_line
from jedi.cli.run_config import run_dir
from jedi.games import resolve_game
from jedi.run.checkpoint_info import read_run_info
from jedi.run.checkpoints import CheckpointError, checkpoint_path
from jedi.run.compatibility import check_ckpt_exists, check_compatible, fresh_start_notice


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
            notice = fresh_start_notice(path, run_dir(cfg))
            if notice and getattr(self, "print_config_options", None) is None:  # `--print_config` starts nothing
                print(f"jedi fit: {notice}", file=sys.stderr)
        file = checkpoint_path(run_dir(cfg), path) if path else None  # `last`: the run's last.ckpt, as Lightning finds it
        if file is not None and file.is_file():
            dynamics = cfg.model.get("dynamics")
            check_compatible(file, read_run_info(file), resolve_game(cfg.data.game),
                             dynamics.class_path if dynamics else None)
        before = cfg.model.as_dict() if file is not None and file.is_file() else None
        try:
            super()._parse_ckpt_path()
        except ArgumentError as e:
            raise CheckpointError(f"{path}: its hyperparameters do not fit the config: {error_line(str(e), [])}") from None
        if before is not None:
            replaced = replaced_values(before, self.config[subcommand].model.as_dict())
            if replaced:
                print(f"jedi {subcommand}: {file}: the checkpoint's model hyperparameters replace the config's: "
                      + "; ".join(replaced), file=sys.stderr)


def flat(values: dict[str, Any], prefix: str = "model") -> dict[str, Any]:
    """Nested config values as {dotted key: leaf value}."""
    out: dict[str, Any] = {}
    for key, value in values.items():
        name = f"{prefix}.{key}"
        out |= flat(value, name) if isinstance(value, dict) else {name: value}
    return out


def replaced_values(config: dict[str, Any], merged: dict[str, Any]) -> list[str]:
    """"key = checkpoint's value (the config's: value)" for every model value the checkpoint's hyperparameters changed
    (class paths aside: another plugin is refused before, so theirs differ only in how the same class is named)."""
    before, after = flat(config), flat(merged)
    return [f"{key} = {after[key]!r} (the config's: {before[key]!r})" for key in sorted(before)
            if key in after and after[key] != before[key] and not key.endswith("class_path")]


class ContinuedMetricsWriter(ExperimentWriter):
    """Lightning's CSV writer, continuing an existing `metrics.csv`: the rows a resumed run logs follow the earlier
    ones, and the rows of the steps it redoes (logged by a killed run after its last checkpoint) are dropped."""

    def _check_log_dir_exists(self) -> None:
        """Keep the existing file and its columns (Lightning's deletes it)."""
        self.redone_dropped = False
        if self._fs.isfile(self.metrics_file_path):
            with self._fs.open(self.metrics_file_path, "r", newline="") as f:
                self.metrics_keys = list(csv.DictReader(f).fieldnames or [])

    def log_metrics(self, metrics_dict: dict[str, Any], step: int | None = None) -> None:
        """Record metrics; the first call drops the file's rows from its step on (they are being redone)."""
        if not self.redone_dropped and step is not None and self._fs.isfile(self.metrics_file_path):
            with self._fs.open(self.metrics_file_path, "r", newline="") as f:
                rows = list(csv.DictReader(f))
            kept = [row for row in rows if row.get("step") not in (None, "") and float(row["step"]) < step]
            if len(kept) < len(rows):
                with self._fs.open(self.metrics_file_path, "w", newline="") as f:
                    writer = csv.DictWriter(f, fieldnames=self.metrics_keys)
                    writer.writeheader()
                    writer.writerows(kept)
        self.redone_dropped = True
        super().log_metrics(metrics_dict, step)


class ResumableCSVLogger(CSVLogger):
    """Lightning's CSVLogger whose `metrics.csv` survives a resume (`ContinuedMetricsWriter`)."""

    @property
    def experiment(self) -> ContinuedMetricsWriter:
        """The writer, created on first use."""
        if self._experiment is None:
            self._fs.makedirs(self.root_dir, exist_ok=True)
            self._experiment = ContinuedMetricsWriter(log_dir=self.log_dir)
        return self._experiment
