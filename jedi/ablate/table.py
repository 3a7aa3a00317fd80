"""The grid's table: each cell's state and last progress line (from its fit.log), live on a TTY, plain otherwise."""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

from rich.console import Console
from rich.live import Live
from rich.table import Table

from jedi.ablate.grid import Cell

PENDING, RUNNING, DONE, FAILED, SKIPPED = "pending", "running", "done", "failed", "skipped(done)"
STYLES = {PENDING: "dim", RUNNING: "cyan", DONE: "green", FAILED: "bold red", SKIPPED: "green dim"}
EPOCH = re.compile(r"epoch (\d+)/(\d+)")
ENV = re.compile(r"env ([\d,]+)/([\d,]+)")
TAIL_BYTES = 16384  # many progress lines' worth, so the last one is found past the warnings Lightning logs between two


@dataclass(frozen=True)
class Progress:
    """What one `jedi fit` progress line says: epoch, env steps, last return (absent early) and ETA."""

    epoch: int
    max_epochs: int
    env_steps: int | None = None
    budget: int | None = None
    last_return: float | None = None
    eta: str | None = None


@dataclass
class Status:
    """A cell's state in this invocation; `detail` says why a failed cell failed (`exit 1`, `worker lost`)."""

    state: str = PENDING
    detail: str = ""

    @property
    def label(self) -> str:
        """`failed (exit 1)`, `running`, ..."""
        return f"{self.state} ({self.detail})" if self.detail else self.state


def parse_progress(line: str) -> Progress | None:
    """The progress line `epoch 12/1000 | env 11,100/100,000 | return 3.00 | ... | ETA 11h17m`, or None for other lines."""
    parts = line.strip().split(" | ")
    epoch = EPOCH.fullmatch(parts[0])
    if not epoch or not parts[-1].startswith("ETA "):
        return None
    fields: dict = {"epoch": int(epoch[1]), "max_epochs": int(epoch[2]), "eta": parts[-1][4:]}
    for part in parts[1:-1]:
        env = ENV.fullmatch(part)
        if env:
            fields["env_steps"], fields["budget"] = (int(n.replace(",", "")) for n in env.groups())
        elif part.startswith("return "):
            try:
                fields["last_return"] = float(part[7:])
            except ValueError:
                return None
    return Progress(**fields)


def last_progress(log: Path) -> Progress | None:
    """The last progress line in a fit.log (read from its end), or None when there is none yet."""
    try:
        with log.open("rb") as f:
            f.seek(max(0, f.seek(0, 2) - TAIL_BYTES))
            lines = f.read().decode(errors="replace").splitlines()
    except FileNotFoundError:
        return None
    return next((p for p in map(parse_progress, reversed(lines)) if p), None)


def counts(statuses: dict[Cell, Status]) -> str:
    """`2 running, 3 pending, 1 done, 0 failed, 4 skipped(done)`: the cells in each state."""
    states = [s.state for s in statuses.values()]
    return ", ".join(f"{states.count(state)} {state}" for state in (RUNNING, PENDING, DONE, FAILED, SKIPPED))


def render(statuses: dict[Cell, Status]) -> Table:
    """The grid as a table: one row per cell with its state, epoch, env steps, last return and ETA."""
    table = Table(caption=counts(statuses))
    for column in ("variant", "game", "seed", "state", "epoch", "env steps", "return", "ETA"):
        table.add_column(column, justify="right" if column in ("seed", "epoch", "env steps", "return") else "left")
    for cell, status in statuses.items():
        p = last_progress(cell.log)
        env = f"{p.env_steps:,}/{p.budget:,}" if p and p.env_steps is not None else ""
        ret = f"{p.last_return:.2f}" if p and p.last_return is not None else ""
        eta = p.eta if p and status.state == RUNNING else ""
        table.add_row(cell.variant, cell.game, str(cell.seed), f"[{STYLES[status.state]}]{status.label}",
                      f"{p.epoch}/{p.max_epochs}" if p else "", env, ret, eta)
    return table


class GridDisplay:
    """The live table: redrawn in place on a terminal, printed whenever a cell's state changes otherwise (CI logs)."""

    def __init__(self, statuses: dict[Cell, Status], console: Console | None = None) -> None:
        self.statuses = statuses
        self.console = console or Console()
        if not self.console.is_terminal:
            self.console.width = max(self.console.width, 160)
        self._live: Live | None = None
        self._printed: list[str] | None = None

    def __enter__(self) -> GridDisplay:
        """Start the in-place table on a terminal; print the initial table otherwise."""
        if self.console.is_terminal:
            self._live = Live(render(self.statuses), console=self.console, auto_refresh=False)
            self._live.start()
        self.refresh()
        return self

    def __exit__(self, *exc: object) -> None:
        """Leave the final table on screen."""
        if self._live:
            self._live.stop()

    def refresh(self) -> None:
        """Redraw the live table, or print the plain table if a state changed since the last one."""
        if self._live:
            self._live.update(render(self.statuses), refresh=True)
            return
        labels = [s.label for s in self.statuses.values()]
        if labels != self._printed:
            self._printed = labels
            self.console.print(render(self.statuses))
