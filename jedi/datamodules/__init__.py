"""Data side of training: episode replay, segment sampling and the online replay DataModule.

Names are imported lazily, so `jedi.datamodules.replay` can be used without importing Lightning.
"""

import importlib
from typing import Any

_EXPORTS = {
    "EpisodeReplay": "jedi.datamodules.replay",
    "ReplayError": "jedi.datamodules.replay",
    "Segments": "jedi.datamodules.sampling",
    "sample_segments": "jedi.datamodules.sampling",
    "OnlineReplayDataModule": "jedi.datamodules.online",
    "Phase": "jedi.datamodules.phases",
    "diamond_phases": "jedi.datamodules.phases",
    "PHASES": "jedi.datamodules.phases",
}
__all__ = list(_EXPORTS)


def __getattr__(name: str) -> Any:
    """Import an exported name from its module on first use."""
    if name not in _EXPORTS:
        raise AttributeError(f"module 'jedi.datamodules' has no attribute {name!r}")
    return getattr(importlib.import_module(_EXPORTS[name]), name)
