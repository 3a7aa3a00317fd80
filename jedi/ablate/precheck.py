"""Every variant's `jedi fit` config parsed before any cell starts: a typo is one line, not one failure per cell."""

from __future__ import annotations

from jedi.ablate.grid import Cell, GridError, fit_arguments


def check_cell_configs(cells: list[Cell], extra: list[str]) -> None:
    """Parse each variant's configs + the extra arguments as its first cell's fit would (nothing built or written);
    the first rejected one is a GridError naming the variant and the configs."""
    from jedi.cli.fit import check_fit_config  # Lightning and torch: imported only when a grid is about to start
    from jedi.cli.parse_errors import ConfigError
    from jedi.cli.run_config import OneDeviceError
    from jedi.datamodules.phases import PhaseError
    from jedi.games import UnknownGameError
    from jedi.run.checkpoints import CheckpointError
    from jedi.run.configs import ConfigNotFoundError

    first = {}
    for cell in cells:
        first.setdefault(cell.configs, cell)
    for configs, cell in first.items():
        try:
            check_fit_config(fit_arguments(cell, extra, resume=False))
        except (ConfigError, ConfigNotFoundError, CheckpointError, OneDeviceError, PhaseError, UnknownGameError) as e:
            names = " + ".join(config.name for config in configs)
            raise GridError(f"variant {cell.variant} ({names}{' + the extra arguments' if extra else ''}): {e}") from None
