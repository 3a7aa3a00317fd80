"""A run's score files: `scores.json` (the final test episodes' returns), `evaluations.csv` (the evaluations during
training), their content and their atomic writes."""

from __future__ import annotations

import csv
import io
import json
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

SCORES_FILE = "scores.json"
EVALUATIONS_FILE = "evaluations.csv"
EVALUATION_COLUMNS = ("method", "game", "seed", "epoch", "env_steps", "train_s", "episodes", "return_mean", "return_std")


def scores_record(method: str, game: str, seed: int, env_steps: int, returns: Sequence[float],
                  lengths: Sequence[int], times: dict[str, float] | None = None) -> dict[str, Any]:
    """The per-run score file's content, as `jedi report --runs` reads it; `times`: wall-clock seconds such as
    `train_s` (the fit's training, resumed runs included) and `evaluation_s` (these episodes)."""
    return {"method": method, "game": game, "seed": seed, "env_steps": env_steps, "episode_returns": list(returns),
            "episode_lengths": list(lengths), "mean_return": float(np.mean(returns)),
            **{key: round(value, 3) for key, value in (times or {}).items()}}


def write_text_atomic(path: Path, text: str) -> None:
    """Write `text` to `path` through a temporary file and a rename (never a half-written file)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    tmp.write_text(text)
    os.replace(tmp, path)


def write_json_atomic(path: Path, data: dict[str, Any]) -> None:
    """Write JSON to `path` atomically."""
    write_text_atomic(path, json.dumps(data, indent=1) + "\n")


def write_evaluations(path: Path, rows: Sequence[dict[str, Any]]) -> None:
    """Write the evaluations during training (one row per evaluation, `EVALUATION_COLUMNS`) atomically."""
    out = io.StringIO()
    writer = csv.DictWriter(out, fieldnames=EVALUATION_COLUMNS, lineterminator="\n")
    writer.writeheader()
    writer.writerows(rows)
    write_text_atomic(path, out.getvalue())
