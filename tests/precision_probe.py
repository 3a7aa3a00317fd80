"""`DtypeProbe`: a callback a test adds to a real `jedi fit` (`--trainer.callbacks+=tests.precision_probe.DtypeProbe`)
that records the dtypes the run's modules compute in, per training phase, into `<run>/dtypes.json`."""

from __future__ import annotations

import json
from collections import defaultdict
from pathlib import Path
from typing import Any

import lightning as L
import torch
from torch import nn

OUTSIDE = "outside"  # forwards outside a training step: the collector's policy, diagnostics


class DtypeProbe(L.Callback):
    """Forward hooks on every Conv2d and on the heads of R and of the actor-critic; each training step's loss dtype.

    `dtypes.json`: {phase or "outside": {"conv": [dtypes], "reward_head": [...], "policy": [...], "value": [...],
    "loss": [...]}}, each list the distinct dtypes seen.
    """

    def __init__(self) -> None:
        self.phase = OUTSIDE
        self.seen: dict[str, dict[str, set[str]]] = defaultdict(lambda: defaultdict(set))

    def hook(self, name: str) -> Any:
        """A forward hook recording the output's dtype under `name` and the current phase."""
        def record(module: nn.Module, args: Any, output: Any) -> None:
            self.seen[self.phase][name].add(str(output.dtype))
        return record

    def on_fit_start(self, trainer: L.Trainer, pl_module: L.LightningModule) -> None:
        """Hook the convolutions and the heads."""
        for module in pl_module.modules():
            if isinstance(module, nn.Conv2d):
                module.register_forward_hook(self.hook("conv"))
        pl_module.world_model.reward_end.head.register_forward_hook(self.hook("reward_head"))
        pl_module.actor_critic.net.policy.register_forward_hook(self.hook("policy"))
        pl_module.actor_critic.net.value.register_forward_hook(self.hook("value"))

    def on_train_batch_start(self, trainer: L.Trainer, pl_module: L.LightningModule, batch: Any, batch_idx: int) -> None:
        """The forwards until the batch's end belong to its phase."""
        self.phase = batch["phase"]

    def on_train_batch_end(self, trainer: L.Trainer, pl_module: L.LightningModule, outputs: Any, batch: Any,
                           batch_idx: int) -> None:
        """Record the loss's dtype; later forwards are outside a training step."""
        loss: torch.Tensor = outputs["loss"]
        self.seen[self.phase]["loss"].add(str(loss.dtype))
        self.phase = OUTSIDE

    def on_fit_end(self, trainer: L.Trainer, pl_module: L.LightningModule) -> None:
        """Write `<run>/dtypes.json`."""
        seen = {phase: {name: sorted(d) for name, d in names.items()} for phase, names in self.seen.items()}
        (Path(trainer.default_root_dir) / "dtypes.json").write_text(json.dumps(seen, indent=1))
