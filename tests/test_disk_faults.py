"""A disk that refuses a write (here a file-size limit, RLIMIT_FSIZE: real writes that fail with EFBIG) during a
checkpoint or a replay write: a one-line error naming the file, exit status 1, and the previous checkpoint +
replay pair resumes (tests/training/tiny_catch.yaml, in subprocesses on one thread)."""

from __future__ import annotations

import csv
import hashlib
import os
import subprocess
import sys
from pathlib import Path

import pytest
import torch

from tests.helpers import ONE_THREAD, jedi

ROOT = Path(__file__).resolve().parents[1]
TINY = ROOT / "tests" / "training" / "tiny_catch.yaml"
HINT = " (the last checkpoint and its replay are intact: make room, then resume with --ckpt_path last)"
FRESH_HINT = " (no checkpoint was written yet: make room, then start the fit again)"  # a run refused before its first
# `python -m jedi ARGS` in a process whose files may not grow past LIMIT bytes (a checkpoint of the tiny run is 1.8 MB)
LIMIT = 1 << 20
LIMITED = (f"import os, resource, sys; resource.setrlimit(resource.RLIMIT_FSIZE, ({LIMIT}, {LIMIT})); "
           "os.execv(sys.executable, [sys.executable, '-m', 'jedi', *sys.argv[1:]])")


def jedi_limited(*args: str) -> subprocess.CompletedProcess:
    """`jedi ARGS` under the file-size limit."""
    return subprocess.run([sys.executable, "-c", LIMITED, *args], cwd=ROOT, capture_output=True, text=True, timeout=600,
                          env={**os.environ, **ONE_THREAD})


def digest(path: Path) -> str:
    """The file's SHA-256."""
    return hashlib.sha256(path.read_bytes()).hexdigest()


def csv_epochs(run: Path) -> list[int]:
    """The epochs of the rows of the run's metrics.csv that carry an epoch."""
    with (run / "csv" / "metrics.csv").open() as f:
        return sorted({int(float(r["epoch"])) for r in csv.DictReader(f) if r.get("epoch")})


@pytest.mark.integration
def test_a_checkpoint_the_disk_refuses_keeps_the_previous_one_and_the_run_resumes(tmp_path):
    run = tmp_path / "run"
    fit = ("fit", "--config", str(TINY), "--trainer.default_root_dir", str(run))
    jedi(*fit, "--trainer.max_epochs", "1", env=ONE_THREAD)
    last = run / "checkpoints" / "last.ckpt"
    before = digest(last)
    refused = jedi_limited(*fit, "--ckpt_path", "last")
    assert refused.returncode == 1 and "Traceback" not in refused.stderr
    assert refused.stderr.splitlines()[-1] == (f"jedi fit: error: {last}: cannot write the checkpoint (File too large); "
                                               f"the previous one is unchanged{HINT}")  # after the fit's own lines
    assert digest(last) == before and sorted(p.name for p in last.parent.iterdir()) == ["last.ckpt"]  # no temp file
    jedi(*fit, "--ckpt_path", "last", env=ONE_THREAD)
    checkpoint = torch.load(last, weights_only=True)  # written at the end of the second epoch (0-based 1)
    assert checkpoint["epoch"] == 1 and checkpoint["OnlineReplayDataModule"]["replay"]["n_steps"] == 120
    assert csv_epochs(run) == [0, 1]  # the first epoch's row survived both resumes


@pytest.mark.integration
def test_a_replay_the_disk_cannot_grow_before_any_checkpoint_says_to_start_again_which_works(tmp_path):
    run = tmp_path / "run"
    fit = ("fit", "--config", str(TINY), "--trainer.default_root_dir", str(run), "--trainer.max_epochs", "1")
    refused = jedi_limited(*fit)
    assert refused.returncode == 1 and "Traceback" not in refused.stderr
    frames = run / "replay" / "frames.u8"
    message = f"jedi fit: error: {frames}: cannot grow the replay file to 3.0 MB (File too large){FRESH_HINT}"
    assert refused.stderr.splitlines()[-1] == message
    assert not (run / "checkpoints").exists()
    jedi(*fit, env=ONE_THREAD)  # the same command, with room: a fresh fit, not refused as an existing run
    assert torch.load(run / "checkpoints" / "last.ckpt", weights_only=True)["epoch"] == 0 and csv_epochs(run) == [0]


SAVE = (f"import resource, sys, torch; resource.setrlimit(resource.RLIMIT_FSIZE, ({LIMIT}, {LIMIT})); "
        "from jedi.run.checkpoints import AtomicCheckpointIO, CheckpointWriteError\n"
        "try:\n    AtomicCheckpointIO().save_checkpoint({'w': torch.zeros(1 << 19)}, sys.argv[1])\n"  # 2 MB
        "except CheckpointWriteError as e:\n    print(e)")


@pytest.mark.integration
def test_a_refused_checkpoint_says_the_previous_one_is_unchanged_only_where_there_is_one(tmp_path):
    path = tmp_path / "checkpoints" / "last.ckpt"
    for previous in (None, b"the previous checkpoint"):
        if previous is not None:
            path.write_bytes(previous)
        done = subprocess.run([sys.executable, "-c", SAVE, str(path)], capture_output=True, text=True, timeout=300)
        kept = "; the previous one is unchanged" if previous else ""
        assert done.stdout == f"{path}: cannot write the checkpoint (File too large){kept}\n", done.stderr[-3000:]
        if previous is None:
            assert list(path.parent.iterdir()) == []  # no checkpoint, no temp file
        else:
            assert path.read_bytes() == previous and list(path.parent.iterdir()) == [path]


def test_the_hint_after_a_refused_write_is_true_of_the_run(tmp_path):
    from jedi.cli.fit import disk_hint

    assert disk_hint("jedi fit", tmp_path) == FRESH_HINT and disk_hint("jedi fit", None) == FRESH_HINT
    (tmp_path / "checkpoints").mkdir()
    (tmp_path / "checkpoints" / "epoch0050.ckpt").touch()
    assert disk_hint("jedi fit", tmp_path) == FRESH_HINT  # `--ckpt_path last` needs last.ckpt
    (tmp_path / "checkpoints" / "last.ckpt").touch()
    assert disk_hint("jedi fit", tmp_path) == HINT
    assert "--ckpt_path" not in disk_hint("jedi evaluate", tmp_path)  # an evaluation resumes nothing
