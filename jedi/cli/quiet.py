"""Lightning's messages that say nothing about a jedi run, silenced while `jedi fit` / `jedi evaluate` runs."""

from __future__ import annotations

import logging
import warnings
from collections.abc import Iterator
from contextlib import contextmanager

from lightning.pytorch.utilities.rank_zero import rank_zero_module

# Logged by every Trainer whose loggers include no LitLogger (Lightning's logger connector).
LITLOGGER_TIP = "💡 Tip: For seamless cloud logging and experiment tracking"
# Logged by `seed_everything` on every start: the seed is the config's `seed_everything` (and the run directory's name).
SEED_LOGGER, SEED_SET = "lightning.fabric.utilities.seed", "Seed set to"
# (message regex, category) of warnings Lightning raises on every fit, each about Lightning's code or a case ours is not.
LIGHTNING_WARNINGS = (
    # Lightning's own _pytree builds torch's deprecated LeafSpec when it flattens the train dataloader.
    (r"`isinstance\(treespec, LeafSpec\)` is deprecated", FutureWarning),
    # PhaseBatches' __len__ is exact: the DataModule loads with num_workers=0.
    (r"Your `IterableDataset` has `__len__` defined", UserWarning),
    # `jedi` passes the command's own argv to LightningCLI.
    (r"LightningCLI's args parameter is intended", UserWarning),
)


class DropPrefix(logging.Filter):
    """Drops log records whose message starts with `prefix`."""

    def __init__(self, prefix: str) -> None:
        super().__init__()
        self.prefix = prefix

    def filter(self, record: logging.LogRecord) -> bool:
        """False (drop) for a record whose message starts with the prefix."""
        return not record.getMessage().startswith(self.prefix)


@contextmanager
def quiet_lightning() -> Iterator[None]:
    """Within: no litlogger tip, no "Seed set to N" and none of LIGHTNING_WARNINGS; every other message as usual."""
    tip, seed = DropPrefix(LITLOGGER_TIP), DropPrefix(SEED_SET)
    logger = rank_zero_module.log  # the logger `rank_zero_info` writes to
    logger.addFilter(tip)
    logging.getLogger(SEED_LOGGER).addFilter(seed)
    try:
        with warnings.catch_warnings():
            for message, category in LIGHTNING_WARNINGS:
                warnings.filterwarnings("ignore", message=message, category=category)
            yield
    finally:
        logger.removeFilter(tip)
        logging.getLogger(SEED_LOGGER).removeFilter(seed)
