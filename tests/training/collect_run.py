"""A tiny real Lightning run on Catch: EnvCollector + OnlineReplayDataModule + a probe module.

Used in-process by the tests and as a subprocess
(`python collect_run.py ROOT MAX_EPOCHS [--resume] [--kill-at E] [--stateful-policy]`) for the kill-and-resume test.
"""

from __future__ import annotations

import argparse
import os
import signal
from collections import Counter

import lightning as L
import numpy as np
import torch

from jedi.datamodules.online import OnlineReplayDataModule, Phase
from jedi.run.checkpoints import AtomicCheckpointIO
from jedi.training.collector import EnvCollector

BUDGET = 130  # first epoch: 50..80 random steps until 10 non-zero rewards; then 20 per epoch


class Probe(L.LightningModule):
    """Counts the batches of each phase and checks they hold data (stands in for the agent)."""

    def __init__(self) -> None:
        super().__init__()
        self.w = torch.nn.Parameter(torch.zeros(1))
        self.seen: Counter[str] = Counter()

    def training_step(self, batch: dict, batch_idx: int) -> torch.Tensor:
        self.seen[batch["phase"]] += 1
        assert batch["mask_step"].any(), "a segment batch without a real step"
        return (self.w * batch["obs"].float().mean()).sum()

    def configure_optimizers(self) -> torch.optim.Optimizer:
        return torch.optim.SGD(self.parameters(), lr=0.0)


class CountingPolicy:
    """A Catch policy whose actions depend on its seed and on every step it took before (a stand-in for an LSTM)."""

    def __init__(self, seed: int) -> None:
        self.rng = np.random.default_rng(seed)
        self.steps = 0

    def act(self, obs: np.ndarray, first: np.ndarray) -> np.ndarray:
        self.steps += 1
        return (self.rng.integers(0, 3, size=len(obs)) + self.steps // 7) % 3

    def state_dict(self) -> dict:
        return {"rng": self.rng.bit_generator.state, "steps": self.steps}

    def load_state_dict(self, state: dict) -> None:
        self.rng.bit_generator.state, self.steps = state["rng"], state["steps"]


class PolicyProbe(Probe):
    """The probe with a collection policy that keeps state across epochs, as the agent's does."""

    def collection_policy(self, seed: int) -> CountingPolicy:
        return CountingPolicy(seed)


class KillAt(L.Callback):
    """SIGKILL this process at the start of an epoch (after the previous epoch's checkpoint was written)."""

    def __init__(self, epoch: int) -> None:
        self.epoch = epoch

    def on_train_epoch_start(self, trainer: L.Trainer, pl_module: L.LightningModule) -> None:
        if trainer.current_epoch == self.epoch:
            os.kill(os.getpid(), signal.SIGKILL)


def build(root: str, max_epochs: int, kill_at: int | None = None,
          stateful_policy: bool = False) -> tuple[L.Trainer, Probe, OnlineReplayDataModule]:
    """Trainer, module and datamodule of the probe run in `root`."""
    phases = {"dynamics": Phase(batch_size=4, segment_length=6, steps_per_epoch=2, first_epoch_steps=3),
              "reward_end": Phase(batch_size=4, segment_length=19, steps_per_epoch=2, first_epoch_steps=3, beyond_end=True),
              "actor_critic": Phase(steps_per_epoch=0, first_epoch_steps=0)}  # no imagination: the Probe has none
    collector = EnvCollector("Catch", budget=BUDGET, steps_per_epoch=20, first_epoch_min_steps=50,
                             first_epoch_max_steps=80, first_epoch_min_rewards=10, seed=3)
    callbacks = [collector, L.pytorch.callbacks.ModelCheckpoint(dirpath=f"{root}/checkpoints", save_last=True,
                                                                save_top_k=-1, every_n_epochs=1)]
    if kill_at is not None:
        callbacks.append(KillAt(kill_at))
    trainer = L.Trainer(default_root_dir=root, max_epochs=max_epochs, callbacks=callbacks, logger=False,
                        enable_progress_bar=False, enable_model_summary=False, accelerator="cpu",
                        reload_dataloaders_every_n_epochs=1, plugins=[AtomicCheckpointIO()])
    module = PolicyProbe() if stateful_policy else Probe()
    return trainer, module, OnlineReplayDataModule(phases=phases, seed=5)


if __name__ == "__main__":
    p = argparse.ArgumentParser()
    p.add_argument("root")
    p.add_argument("max_epochs", type=int)
    p.add_argument("--resume", action="store_true")
    p.add_argument("--kill-at", type=int)
    p.add_argument("--stateful-policy", action="store_true")
    a = p.parse_args()
    trainer, module, dm = build(a.root, a.max_epochs, a.kill_at, a.stateful_policy)
    trainer.fit(module, datamodule=dm, ckpt_path="last" if a.resume else None)
    print(f"env_steps={trainer.callbacks[0].env_steps} replay_steps={dm.replay.n_steps}")
