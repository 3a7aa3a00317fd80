"""A resumed run's `csv/metrics.csv` keeps every earlier epoch's row and drops the rows of steps it redoes
(Lightning's own CSVLogger deletes the file when a run resumes)."""

from __future__ import annotations

import csv
from pathlib import Path

from jedi.cli.lightning_private import ResumableCSVLogger


def rows(run: Path) -> list[tuple[int, str]]:
    """(step, value) of every row of the run's metrics.csv."""
    with (run / "csv" / "metrics.csv").open() as f:
        return [(int(r["step"]), r["loss"]) for r in csv.DictReader(f)]


def log(run: Path, steps: range, tag: str, extra_key: bool = False) -> None:
    """A logger on the run directory that logs `loss` = tag at each step, then saves (as Lightning does at the end)."""
    logger = ResumableCSVLogger(save_dir=str(run), name="csv", version="")
    for step in steps:
        logger.log_metrics({"loss": f"{tag}{step}", **({"eval": 1.0} if extra_key else {})}, step=step)
    logger.save()


def test_a_resumed_run_continues_the_file_and_drops_the_redone_steps(tmp_path):
    log(tmp_path, range(0, 10), "a")  # the first run: steps 0-9 ...
    log(tmp_path, range(10, 14), "killed")  # ... killed after its checkpoint at step 9, having logged 10-13
    log(tmp_path, range(10, 20), "b", extra_key=True)  # resumed from step 9: redoes 10-13, a new column appears
    assert rows(tmp_path) == [(s, f"a{s}") for s in range(10)] + [(s, f"b{s}") for s in range(10, 20)]
    with (tmp_path / "csv" / "metrics.csv").open() as f:
        assert csv.DictReader(f).fieldnames == ["eval", "loss", "step"]


def test_a_fresh_logger_writes_a_new_file(tmp_path):
    log(tmp_path, range(3), "a")
    assert rows(tmp_path) == [(0, "a0"), (1, "a1"), (2, "a2")]
