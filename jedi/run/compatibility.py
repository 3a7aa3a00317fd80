"""Whether a checkpoint belongs to the run a config describes: the same game and the same dynamics plugin."""

from __future__ import annotations

import importlib
from pathlib import Path

from jedi.run.checkpoint_info import RunInfo
from jedi.run.checkpoints import CheckpointError, checkpoint_path

LIGHTNING_CKPT_NAMES = ("last", "best", "hpc", "registry")  # `--ckpt_path` values Lightning resolves itself


def plugin_class(class_path: str) -> object:
    """The class a `class_path` names (the path itself where it does not import: compared as text then)."""
    module, _, name = class_path.rpartition(".")
    try:
        return getattr(importlib.import_module(module), name)
    except (ImportError, AttributeError, ValueError):
        return class_path


def check_compatible(path: str | Path, saved: RunInfo, game: str, plugin: str | None) -> None:
    """Raise a one-line CheckpointError naming `path` when its checkpoint (`saved`) is of another game (`game`: its
    canonical name) or dynamics plugin than the config's (Lightning would otherwise load the checkpoint's model config
    over the config's own)."""
    if saved.game is not None and saved.game != game:
        raise CheckpointError(f"{path}: a checkpoint of {saved.game}, the config trains {game}")
    if saved.plugin and plugin and plugin_class(saved.plugin) != plugin_class(plugin):
        raise CheckpointError(f"{path}: a checkpoint of the {saved.plugin.rpartition('.')[2]} dynamics plugin, the "
                              f"config's is {plugin.rpartition('.')[2]} (model.dynamics.class_path)")


def check_ckpt_exists(ckpt_path: str | None) -> None:
    """Raise a CheckpointError for a `--ckpt_path` file that does not exist (Lightning's names aside)."""
    if ckpt_path and ckpt_path not in LIGHTNING_CKPT_NAMES and not Path(ckpt_path).is_file():
        raise CheckpointError(f"{ckpt_path}: no such checkpoint file")


def fresh_start_notice(ckpt_path: str | None, run_dir: Path) -> str | None:
    """The line to print when `--ckpt_path last` finds no last.ckpt in `run_dir` (Lightning then starts the fit from
    the beginning, as a job script that always resumes needs, which also hides a mistyped directory); else None."""
    if ckpt_path != "last" or checkpoint_path(run_dir, "last").is_file():
        return None
    return f"--ckpt_path last: no checkpoint in {Path(run_dir) / 'checkpoints'}: the fit starts from the beginning"
