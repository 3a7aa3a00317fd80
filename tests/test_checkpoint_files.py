"""The checkpoint files `jedi fit` configures: last.ckpt after every epoch, epochNNNN.ckpt every N epochs, both
atomic; `--ckpt_path last` resolves to last.ckpt; and the one private Lightning hook the CLI relies on."""

from __future__ import annotations

from pathlib import Path

import lightning as L
import torch
from lightning.pytorch.callbacks import ModelCheckpoint
from lightning.pytorch.cli import LightningCLI
from lightning.pytorch.demos.boring_classes import BoringModel

from jedi.cli.fit import make_cli
from jedi.run.checkpoints import AtomicCheckpointIO, checkpoint_path

ROOT = Path(__file__).resolve().parents[1]
DEBUG = ROOT / "configs" / "debug.yaml"


def fit_callbacks(tmp_path: Path, every: int) -> tuple[list[ModelCheckpoint], list]:
    """The checkpoint callbacks and plugins `jedi fit` builds for a run in tmp_path (periodic every `every` epochs)."""
    cli = make_cli(["--config", str(DEBUG), "--trainer.default_root_dir", str(tmp_path),
                    "--periodic_checkpoint.every_n_epochs", str(every)], run=False)
    return cli.trainer.checkpoint_callbacks, cli.trainer.strategy.checkpoint_io


def test_last_every_epoch_and_the_periodic_files_every_n_epochs(tmp_path):
    callbacks, checkpoint_io = fit_callbacks(tmp_path, every=2)
    assert isinstance(checkpoint_io, AtomicCheckpointIO)
    seen = []

    def last_epoch() -> int:
        return torch.load(tmp_path / "checkpoints" / "last.ckpt", weights_only=True)["epoch"]

    class Record(L.Callback):
        def on_train_epoch_start(self, trainer, pl_module):  # (Lightning runs checkpoint callbacks last in a hook)
            if trainer.current_epoch:
                seen.append(last_epoch())

    trainer = L.Trainer(max_epochs=5, limit_train_batches=2, limit_val_batches=0, logger=False, enable_progress_bar=False,
                        enable_model_summary=False, callbacks=[*callbacks, Record()], plugins=[checkpoint_io])
    trainer.fit(BoringModel())
    assert [*seen, last_epoch()] == [0, 1, 2, 3, 4]  # after every epoch, last.ckpt holds the epoch just ended
    files = sorted(p.name for p in (tmp_path / "checkpoints").iterdir())
    # after the 2nd and the 4th epoch, named as the progress lines count epochs; no last-v1.ckpt, no temp files left
    assert files == ["epoch0002.ckpt", "epoch0004.ckpt", "last.ckpt"]


def test_ckpt_path_last_resumes_from_last_ckpt(tmp_path):
    callbacks, checkpoint_io = fit_callbacks(tmp_path, every=50)
    args = {"limit_train_batches": 2, "limit_val_batches": 0, "logger": False, "enable_progress_bar": False,
            "enable_model_summary": False, "plugins": [checkpoint_io]}
    L.Trainer(max_epochs=2, callbacks=callbacks, **args).fit(BoringModel())
    callbacks, _ = fit_callbacks(tmp_path, every=50)
    trainer = L.Trainer(max_epochs=3, callbacks=callbacks, **args)
    trainer.fit(BoringModel(), ckpt_path="last")
    assert trainer.ckpt_path == str(tmp_path / "checkpoints" / "last.ckpt") and trainer.current_epoch == 3


def test_lightning_still_reads_ckpt_path_between_parsing_and_instantiation():
    """jedi.cli.lightning_private overrides LightningCLI._parse_ckpt_path: this breaks if Lightning moves it."""
    order = []

    class Spy(LightningCLI):
        def parse_arguments(self, parser, args):
            super().parse_arguments(parser, args)
            order.append("parse_arguments")

        def _parse_ckpt_path(self):
            order.append("_parse_ckpt_path")
            super()._parse_ckpt_path()

        def before_instantiate_classes(self):
            order.append("before_instantiate_classes")

    Spy(BoringModel, run=False, args=["--trainer.logger", "false"])
    assert order == ["parse_arguments", "_parse_ckpt_path", "before_instantiate_classes"]


def test_a_checkpoint_by_name_or_by_path(tmp_path):
    run = tmp_path / "run"
    assert checkpoint_path(run, "last") == run / "checkpoints" / "last.ckpt"
    assert checkpoint_path(run, "epoch0010.ckpt") == run / "checkpoints" / "epoch0010.ckpt"
    assert checkpoint_path(run, str(tmp_path / "elsewhere.ckpt")) == tmp_path / "elsewhere.ckpt"  # a path stays one
    (tmp_path / "here.ckpt").write_bytes(b"")
    assert checkpoint_path(run, str(tmp_path / "here.ckpt")) == tmp_path / "here.ckpt"


def test_a_save_removes_the_half_written_checkpoints_of_killed_fits_and_keeps_the_others(tmp_path):
    stale = tmp_path / ".last.ckpt.tmp-999999"  # what a fit SIGKILLed inside a checkpoint write leaves
    stale.write_bytes(b"half")
    other = tmp_path / ".epoch=49.ckpt.tmp-999999"
    other.write_bytes(b"half")
    AtomicCheckpointIO().save_checkpoint({"step": 3}, tmp_path / "last.ckpt")
    assert not stale.exists() and other.exists()  # only the temp files of the file just written
    assert AtomicCheckpointIO().load_checkpoint(tmp_path / "last.ckpt") == {"step": 3}
    assert sorted(p.name for p in tmp_path.iterdir()) == [".epoch=49.ckpt.tmp-999999", "last.ckpt"]
