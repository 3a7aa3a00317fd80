"""Reading scores: the shipped baselines, score CSVs, published per-seed JSONs and run directories."""

from __future__ import annotations

import csv
import json
import math
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from jedi.games import UnknownGameError, canonical_game, read_data_csv
from jedi.run.scores import SCORES_FILE
from jedi.scoring.hns import hns
from jedi.scoring.scores import MethodScores

RUN_FIELDS = ("method", "game", "seed", "env_steps", "episode_returns", "mean_return")


class ScoreFileError(ValueError):
    """A score file that cannot be read; the message names the file and the problem."""


@dataclass(frozen=True)
class Run:
    """One run's final HNS, with where it came from (for duplicate and error messages)."""

    method: str
    game: str
    seed: str
    hns: float
    source: str


def load_baselines() -> list[MethodScores]:
    """The paper's seven methods: per-game means (all) and per-run HNS (all but SimPLE)."""
    means: dict[str, dict[str, float]] = {}
    for row in read_data_csv("atari100k_mean_scores.csv"):
        means.setdefault(row["method"], {})[row["game"]] = float(row["score"])
    runs: dict[str, dict[str, list[float]]] = {}
    for row in read_data_csv("atari100k_run_hns.csv"):
        runs.setdefault(row["method"], {}).setdefault(row["game"], []).append(float(row["hns"]))
    methods = []
    for name, table in means.items():
        scores = MethodScores.from_means(name, table)
        if name in runs:
            scores = scores.with_runs({g: np.array(v) for g, v in runs[name].items()})
        methods.append(scores)
    return methods


def _number(value: Any, where: str, what: str) -> float:
    """A finite float, or a ScoreFileError saying where the bad value is."""
    if isinstance(value, bool):
        raise ScoreFileError(f"{where}: {what} {value!r} is not a number")
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise ScoreFileError(f"{where}: {what} {value!r} is not a number") from None
    if not math.isfinite(x):
        raise ScoreFileError(f"{where}: {what} {value!r} is not a finite number")
    return x


def _game(name: Any, where: str) -> str:
    """The canonical game name, or a ScoreFileError with the closest valid name."""
    try:
        return canonical_game(str(name))
    except UnknownGameError as e:
        raise ScoreFileError(f"{where}: {e}") from None


def _read_text(path: Path) -> str:
    """The file's text, or a ScoreFileError when it is missing, unreadable, not UTF-8 or empty."""
    try:
        text = path.read_text(encoding="utf-8-sig")
    except UnicodeDecodeError:
        raise ScoreFileError(f"{path}: not a UTF-8 text file") from None
    except OSError as e:
        raise ScoreFileError(f"{path}: {e.strerror or e}") from None
    if not text.strip():
        raise ScoreFileError(f"{path}: empty file")
    return text


def read_csv_runs(path: Path) -> list[Run]:
    """Runs from a CSV with columns method,game,seed and score (raw) or hns."""
    reader = csv.DictReader(_read_text(path).splitlines())
    header = [c.strip() for c in reader.fieldnames or []]
    if not header:
        raise ScoreFileError(f"{path}: empty file")
    reader.fieldnames = header
    value_column = "score" if "score" in header else "hns" if "hns" in header else None
    missing = [c for c in ("method", "game", "seed") if c not in header] + ([] if value_column else ["score"])
    if missing:
        raise ScoreFileError(f"{path}: missing column(s) {', '.join(missing)}; expected method,game,seed,score")
    runs = []
    for row in reader:
        where = f"{path}: line {reader.line_num}"
        if None in row.values() or not row["method"]:
            raise ScoreFileError(f"{where}: row has missing fields")
        game = _game(row["game"], where)
        value = _number(row[value_column], where, value_column)
        value = hns(game, value) if value_column == "score" else value
        runs.append(Run(row["method"].strip(), game, row["seed"].strip(), value, str(path)))
    if not runs:
        raise ScoreFileError(f"{path}: no score rows under the header")
    return runs


def _run_file_runs(doc: dict[str, Any], path: Path) -> list[Run]:
    """The one run of a run file (`scores.json`, written by `jedi fit`; `jedi evaluate` writes the same keys)."""
    missing = [k for k in RUN_FIELDS if k not in doc]
    if missing:
        raise ScoreFileError(f"{path}: run file lacks field(s) {', '.join(missing)}")
    returns = doc["episode_returns"]
    if not isinstance(returns, list) or not returns:
        raise ScoreFileError(f"{path}: episode_returns must be a non-empty list of numbers")
    for i, r in enumerate(returns):
        _number(r, str(path), f"episode_returns[{i}]")
    game = _game(doc["game"], str(path))
    score = _number(doc["mean_return"], str(path), "mean_return")
    return [Run(str(doc["method"]), game, str(doc["seed"]), hns(game, score), str(path))]


def read_json_runs(path: Path, name: str | None = None) -> list[Run]:
    """Runs from a published `{"Game": [score_seed1, ...]}` JSON (method = file stem or `name`), or a run file."""
    try:
        doc = json.loads(_read_text(path))
    except json.JSONDecodeError as e:
        raise ScoreFileError(f"{path}: not valid JSON ({e.msg} at line {e.lineno})") from None
    if isinstance(doc, dict) and "episode_returns" in doc:
        return _run_file_runs(doc, path)
    if not isinstance(doc, dict) or not doc:
        raise ScoreFileError(f'{path}: expected an object {{"Game": [score_seed1, ...]}}, got {type(doc).__name__}')
    method = name or path.stem
    runs = []
    for key, values in doc.items():
        game = _game(key, str(path))
        values = values if isinstance(values, list) else [values]
        if not values:
            raise ScoreFileError(f"{path}: game {key!r} has an empty list of scores")
        for i, value in enumerate(values, start=1):
            if isinstance(value, (list, dict)):
                raise ScoreFileError(f'{path}: game {key!r} must map to a list of numbers, as {{"Game": [score_seed1, ...]}}')
            runs.append(Run(method, game, str(i), hns(game, _number(value, str(path), f"{key} seed {i} score")), str(path)))
    return runs


def read_score_file(path: Path, name: str | None = None) -> list[Run]:
    """Runs from a `.csv` or `.json` score file."""
    if not path.is_file():
        raise ScoreFileError(f"{path}: no such file")
    if path.suffix.lower() == ".csv":
        runs = read_csv_runs(path)
        return [Run(name, r.game, r.seed, r.hns, r.source) for r in runs] if name else runs
    if path.suffix.lower() == ".json":
        return read_json_runs(path, name)
    raise ScoreFileError(f"{path}: unknown score file type (expected .csv or .json)")


def read_run_dirs(dirs: Iterable[Path]) -> list[Run]:
    """Runs from every `scores.json` found (recursively) under the given run directories."""
    runs = []
    for d in dirs:
        if not d.is_dir():
            raise ScoreFileError(f"{d}: not a directory")
        files = sorted(d.rglob(SCORES_FILE))
        if not files:
            raise ScoreFileError(f"{d}: no {SCORES_FILE} found under this directory")
        for path in files:
            runs.extend(read_json_runs(path))
    return runs


def group_runs(runs: list[Run]) -> list[MethodScores]:
    """One MethodScores per method, in first-seen order; a (method, game, seed) seen twice is an error."""
    seen: dict[tuple[str, str, str], str] = {}
    table: dict[str, dict[str, list[float]]] = {}
    for r in runs:
        key = (r.method, r.game, r.seed)
        if key in seen:
            what = f"method {r.method}, game {r.game}, seed {r.seed}"
            raise ScoreFileError(f"{r.source}: duplicate run ({what}), also in {seen[key]}")
        seen[key] = r.source
        table.setdefault(r.method, {}).setdefault(r.game, []).append(r.hns)
    return [MethodScores.from_runs(name, per_game, raw=False) for name, per_game in table.items()]
