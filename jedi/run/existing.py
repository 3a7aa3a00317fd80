"""A run directory that already holds a run: what it holds (for the refusal of a fresh `jedi fit` over it), and
clearing it (`--overwrite`)."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

from jedi.run.checkpoint_info import read_run_info
from jedi.run.checkpoints import CheckpointError
from jedi.run.scores import SCORES_FILE

CHECKPOINTS = "checkpoints"
RUN_ENTRIES = (CHECKPOINTS, "replay", "tensorboard", "csv", "wandb", "dream", "episodes", SCORES_FILE,
               "evaluations.csv", "config.yaml")  # what a fit writes into its directory; --overwrite removes these


class ExistingRunError(RuntimeError):
    """A fresh `jedi fit` asked for in a directory that holds a run's checkpoints or final score."""


def holds_run(run_dir: Path) -> bool:
    """Whether `run_dir` holds a run: a checkpoint in `checkpoints/` or a final `scores.json`."""
    return (run_dir / SCORES_FILE).is_file() or any((run_dir / CHECKPOINTS).glob("*.ckpt"))


def newest_checkpoint(run_dir: Path) -> Path | None:
    """`checkpoints/last.ckpt`, else the newest `*.ckpt` there, else None."""
    last = run_dir / CHECKPOINTS / "last.ckpt"
    if last.is_file():
        return last
    found = sorted((run_dir / CHECKPOINTS).glob("*.ckpt"), key=lambda p: p.stat().st_mtime)
    return found[-1] if found else None


def describe_run(run_dir: Path, max_epochs: int | None, budget: int | None) -> str:
    """`Breakout, epoch 12 of 1000, 6,100 of 100,000 env steps` (or `finished`) from the run's newest checkpoint."""
    parts = []
    scores = run_dir / SCORES_FILE
    if scores.is_file():
        try:
            game = json.loads(scores.read_text()).get("game")
        except (OSError, ValueError, AttributeError):
            game = None
        parts.append(f"{game + ', ' if game else ''}finished ({SCORES_FILE})")
    path = newest_checkpoint(run_dir)
    if path is not None:
        try:
            info = read_run_info(path)
        except CheckpointError:
            parts.append(f"{path.name} unreadable")
        else:
            of_epochs = f" of {max_epochs}" if max_epochs else ""
            of_budget = f" of {budget:,}" if budget else ""
            epoch = f"epoch {info.epoch}{of_epochs}"
            reached = f"{epoch}, {info.env_steps:,}{of_budget} env steps" if info.env_steps is not None else epoch
            parts.append(f"{info.game + ', ' if info.game and not scores.is_file() else ''}{reached} ({path.name})")
    return "; ".join(parts)


def refuse_existing_run(run_dir: Path, max_epochs: int | None, budget: int | None) -> None:
    """Raise a one-line ExistingRunError when `run_dir` holds a run; a fresh fit would overwrite it."""
    if holds_run(run_dir):
        raise ExistingRunError(f"{run_dir} already holds a run ({describe_run(run_dir, max_epochs, budget)}): resume it "
                               "with --ckpt_path last, or start it over with --overwrite true (deletes it)")


def clear_run(run_dir: Path) -> None:
    """Remove what a fit and `jedi evaluate` wrote into `run_dir` (checkpoints, replay, logs, scores), keeping anything else."""
    for entry in [*(run_dir / name for name in RUN_ENTRIES), *run_dir.glob("scores_*.json")]:
        if entry.is_dir():
            shutil.rmtree(entry)
        elif entry.exists():
            entry.unlink()
