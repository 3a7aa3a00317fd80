"""`RunInfo`: what a checkpoint says about its run (game, env steps, dynamics plugin, epoch), read in one place."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from jedi.run.checkpoints import load_checkpoint_file


@dataclass(frozen=True)
class RunInfo:
    """A checkpoint's record of its run; None where it records nothing (a checkpoint saved from Python, not a fit)."""

    game: str | None = None  # the game its replay was collected on
    env_steps: int | None = None  # env steps the collector had taken when it was written
    plugin: str | None = None  # the class path of its dynamics plugin (the Agent's hyperparameters)
    epoch: int = 0  # the 1-based epoch it was written in (0 without Lightning's epoch)

    @classmethod
    def of(cls, checkpoint: dict[str, Any]) -> RunInfo:
        """What a loaded checkpoint records."""
        dynamics = checkpoint.get("hyper_parameters", {}).get("dynamics")
        steps = next((int(state["env_steps"]) for state in checkpoint.get("callbacks", {}).values()
                      if isinstance(state, dict) and "env_steps" in state), None)
        return cls(game=checkpoint.get("OnlineReplayDataModule", {}).get("game"), env_steps=steps,
                   plugin=dynamics.get("class_path") if isinstance(dynamics, dict) else None,
                   epoch=int(checkpoint.get("epoch", -1)) + 1)


def read_run_info(path: str | Path) -> RunInfo:
    """The RunInfo of the checkpoint file `path`, loaded with `weights_only=True` (CheckpointError if unreadable)."""
    return RunInfo.of(load_checkpoint_file(path))
