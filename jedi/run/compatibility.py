"""Whether a checkpoint belongs to the run a config describes: the same game and the same dynamics plugin."""

from __future__ import annotations

import importlib
from pathlib import Path
from typing import Any

from jedi.run.checkpoints import CheckpointError

LIGHTNING_CKPT_NAMES = ("last", "best", "hpc", "registry")  # `--ckpt_path` values Lightning resolves itself


def plugin_class(class_path: str) -> object:
    """The class a `class_path` names (the path itself where it does not import: compared as text then)."""
    module, _, name = class_path.rpartition(".")
    try:
        return getattr(importlib.import_module(module), name)
    except (ImportError, AttributeError, ValueError):
        return class_path


def checkpoint_game(checkpoint: dict[str, Any]) -> str | None:
    """The game the checkpoint's run was collected on (None for checkpoints that do not record it)."""
    return checkpoint.get("OnlineReplayDataModule", {}).get("game")


def checkpoint_plugin(checkpoint: dict[str, Any]) -> str | None:
    """The class path of the checkpoint's dynamics plugin (None without the Agent's hyperparameters)."""
    dynamics = checkpoint.get("hyper_parameters", {}).get("dynamics")
    return dynamics.get("class_path") if isinstance(dynamics, dict) else None


def check_compatible(path: str | Path, checkpoint: dict[str, Any], game: str, plugin: str | None) -> None:
    """Raise a one-line CheckpointError naming `path` when the checkpoint is of another game (`game`: its canonical
    name) or dynamics plugin than the config's (Lightning would otherwise load the checkpoint's model config over
    the config's own)."""
    saved_game = checkpoint_game(checkpoint)
    if saved_game is not None and saved_game != game:
        raise CheckpointError(f"{path}: a checkpoint of {saved_game}, the config trains {game}")
    saved_plugin = checkpoint_plugin(checkpoint)
    if saved_plugin and plugin and plugin_class(saved_plugin) != plugin_class(plugin):
        raise CheckpointError(f"{path}: a checkpoint of the {saved_plugin.rpartition('.')[2]} dynamics plugin, the "
                              f"config's is {plugin.rpartition('.')[2]} (model.dynamics.class_path)")


def check_ckpt_exists(ckpt_path: str | None) -> None:
    """Raise a CheckpointError for a `--ckpt_path` file that does not exist (Lightning's names aside)."""
    if ckpt_path and ckpt_path not in LIGHTNING_CKPT_NAMES and not Path(ckpt_path).is_file():
        raise CheckpointError(f"{ckpt_path}: no such checkpoint file")
