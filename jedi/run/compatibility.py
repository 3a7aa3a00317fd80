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


def check_ckpt_exists(ckpt_path: str | None, run_dir: Path | None) -> None:
    """Raise a CheckpointError for a `--ckpt_path` file that does not exist (Lightning's other names aside), and for
    `last` where `run_dir` (None: not checked) holds no last.ckpt (Lightning would warn and start a fresh fit)."""
    if ckpt_path == "last" and run_dir is not None and not checkpoint_path(run_dir, "last").is_file():
        raise CheckpointError(f"--ckpt_path last: no checkpoint to resume in {Path(run_dir) / 'checkpoints'} (a fresh "
                              f"fit: leave --ckpt_path out)")
    if ckpt_path and ckpt_path not in LIGHTNING_CKPT_NAMES and not Path(ckpt_path).is_file():
        raise CheckpointError(f"{ckpt_path}: no such checkpoint file")
