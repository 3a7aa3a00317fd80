"""Learning curves from runs' `evaluations.csv`: the evaluation return against env steps and against wall-clock
time, the mean over seeds and a bootstrap interval of it, per game and method (the paper's training curves)."""

from __future__ import annotations

import csv
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import numpy as np

from jedi.games import resolve_game
from jedi.run.scores import EVALUATION_COLUMNS, EVALUATIONS_FILE
from jedi.scoring.bootstrap import DEFAULT_CONFIDENCE, DEFAULT_REPS, method_rng
from jedi.scoring.io import ScoreFileError

Axis = Literal["env_steps", "train_s"]


@dataclass(frozen=True)
class Curve:
    """One run's evaluations during training, in epoch order."""

    method: str
    game: str
    seed: str
    env_steps: np.ndarray  # (n,) env steps at each evaluation
    train_s: np.ndarray  # (n,) the run's wall-clock seconds at each evaluation
    returns: np.ndarray  # (n,) mean evaluation return


def read_curve(path: Path) -> Curve | None:
    """The run's curve from its `evaluations.csv` (None when it has no rows); a malformed file is a ScoreFileError."""
    try:
        with path.open(newline="") as f:
            reader = csv.DictReader(f)
            missing = [c for c in EVALUATION_COLUMNS if c not in (reader.fieldnames or [])]
            if missing:
                raise ScoreFileError(f"{path}: not an evaluations file (missing column {missing[0]!r})")
            rows = list(reader)
    except UnicodeDecodeError:
        raise ScoreFileError(f"{path}: not a text file") from None
    if not rows:
        return None
    try:
        numbers = np.array([[float(r[c]) for c in ("epoch", "env_steps", "train_s", "return_mean")] for r in rows])
    except (TypeError, ValueError):
        raise ScoreFileError(f"{path}: a row with a missing or non-numeric value") from None
    first = rows[0]
    if any((r["method"], r["game"], r["seed"]) != (first["method"], first["game"], first["seed"]) for r in rows):
        raise ScoreFileError(f"{path}: rows of more than one run")
    order = np.argsort(numbers[:, 0], kind="stable")  # (n,) by epoch
    return Curve(first["method"], resolve_game(first["game"]), first["seed"], env_steps=numbers[order, 1],
                 train_s=numbers[order, 2], returns=numbers[order, 3])


def read_curves(dirs: Iterable[Path]) -> list[Curve]:
    """The curves of every `evaluations.csv` found (recursively) under the given run directories."""
    curves = []
    for d in dirs:
        for path in sorted(Path(d).rglob(EVALUATIONS_FILE)):
            curve = read_curve(path)
            if curve is not None:
                curves.append(curve)
    return curves


def mean_curve(curves: list[Curve], axis: Axis, reps: int = DEFAULT_REPS, seed: int = 0,
               confidence: float = DEFAULT_CONFIDENCE) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(x, mean, low, high): the seeds' returns interpolated onto the union of their x values, their mean, and the
    percentile interval of the mean over `reps` resamples of the seeds (each seed counts only inside its own range)."""
    grid = np.unique(np.concatenate([getattr(c, axis) for c in curves]))  # (G,)
    ys = np.stack([np.interp(grid, getattr(c, axis), c.returns, left=np.nan, right=np.nan) for c in curves])  # (S, G)
    present = ~np.isnan(ys)  # (S, G)
    mean = np.nansum(ys, axis=0) / np.maximum(present.sum(axis=0), 1)  # (G,)
    rng = method_rng(seed, curves[0].method, curves[0].game)
    idx = rng.integers(0, len(curves), size=(reps, len(curves)))  # (reps, S)
    draws = ys[idx]  # (reps, S, G)
    counts = (~np.isnan(draws)).sum(axis=1)  # (reps, G)
    boot = np.where(counts > 0, np.nansum(draws, axis=1) / np.maximum(counts, 1), np.nan)  # (reps, G)
    tail = 50 * (1 - confidence)
    with np.errstate(all="ignore"):
        low, high = np.nanpercentile(boot, [tail, 100 - tail], axis=0)  # (G,), (G,)
    return grid, mean, low, high


def group_curves(curves: list[Curve]) -> dict[str, dict[str, list[Curve]]]:
    """{game: {method: its seeds' curves}}, games sorted, methods in first-seen order; a run seen twice is an error."""
    seen: set[tuple[str, str, str]] = set()
    table: dict[str, dict[str, list[Curve]]] = {}
    for c in curves:
        key = (c.method, c.game, c.seed)
        if key in seen:
            raise ScoreFileError(f"two evaluations.csv files for method {c.method}, game {c.game}, seed {c.seed}")
        seen.add(key)
        table.setdefault(c.game, {}).setdefault(c.method, []).append(c)
    return dict(sorted(table.items()))
