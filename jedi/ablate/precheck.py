"""Every variant's `jedi fit` config checked before any cell starts: a typo is one line, not one failure per cell."""

from __future__ import annotations

import subprocess
import sys

from jedi.ablate.grid import Cell, GridError, fit_arguments

FIT_ERROR = "jedi fit: error: "


def check_cell_configs(cells: list[Cell], extra: list[str]) -> None:
    """Run `jedi fit ... --print_config` for each variant's first cell (it parses and checks the config as the fit
    does, and creates nothing); the first refused one is a GridError naming the variant and the configs."""
    first: dict[tuple, Cell] = {}
    for cell in cells:
        first.setdefault(cell.configs, cell)
    for configs, cell in first.items():
        command = [sys.executable, "-m", "jedi", "fit", *fit_arguments(cell, extra, resume=False), "--print_config"]
        done = subprocess.run(command, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                              text=True)
        if done.returncode != 0:
            errors = [line for line in done.stderr.splitlines() if line.startswith(FIT_ERROR)]
            reason = errors[0].removeprefix(FIT_ERROR) if errors else f"jedi fit exited {done.returncode}"
            names = " + ".join(config.name for config in configs)
            raise GridError(f"variant {cell.variant} ({names}{' + the extra arguments' if extra else ''}): {reason}")
