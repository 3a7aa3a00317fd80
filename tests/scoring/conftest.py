"""Shared fixtures: the shipped baselines and the paper's printed aggregates."""

from __future__ import annotations

import csv
from pathlib import Path

import pytest

from jedi.games import read_data_csv
from jedi.scoring.io import load_baselines
from jedi.scoring.scores import MethodScores
from jedi.scoring.subsets import Split, derive_split

SHARED_BASELINES = Path(__file__).resolve().parents[3] / "shared" / "baselines"


@pytest.fixture(scope="session")
def baselines() -> dict[str, MethodScores]:
    """The seven shipped methods by name."""
    return {m.name: m for m in load_baselines()}


@pytest.fixture(scope="session")
def split() -> Split:
    """The paper's split, derived by rule."""
    return derive_split()


@pytest.fixture(scope="session")
def paper_aggregates() -> list[dict[str, str]]:
    """Rows of paper_aggregates.csv: method, subset, metric, value as printed."""
    return read_data_csv("paper_aggregates.csv")


def write_csv(path: Path, header: list[str], rows: list[list[object]]) -> Path:
    """A small CSV file for a test."""
    with path.open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(header)
        w.writerows(rows)
    return path
