"""Lightning callbacks: environment collection each epoch."""

from jedi.callbacks.collector import EnvCollector

__all__ = ["EnvCollector"]
