"""A run's `scores.json`: its name, its content (the final test episodes' returns) and its atomic write."""

from __future__ import annotations

import json
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

SCORES_FILE = "scores.json"


def scores_record(method: str, game: str, seed: int, env_steps: int, returns: Sequence[float],
                  lengths: Sequence[int]) -> dict[str, Any]:
    """The per-run score file's content, as `jedi report --runs` reads it."""
    return {"method": method, "game": game, "seed": seed, "env_steps": env_steps, "episode_returns": list(returns),
            "episode_lengths": list(lengths), "mean_return": float(np.mean(returns))}


def write_json_atomic(path: Path, data: dict[str, Any]) -> None:
    """Write JSON to `path` through a temporary file and a rename (never a half-written file)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    tmp.write_text(json.dumps(data, indent=1) + "\n")
    os.replace(tmp, path)
