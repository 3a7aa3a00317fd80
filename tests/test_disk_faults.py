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

import torch

from tests.test_fit_command import ONE_THREAD, jedi

ROOT = Path(__file__).resolve().parents[1]
TINY = ROOT / "tests" / "training" / "tiny_catch.yaml"
HINT = " (the last checkpoint and its replay are intact: make room, then resume with --ckpt_path last)"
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


def test_a_checkpoint_the_disk_refuses_keeps_the_previous_one_and_the_run_resumes(tmp_path):
    run = tmp_path / "run"
    fit = ("fit", "--config", str(TINY), "--trainer.default_root_dir", str(run))
    jedi(*fit, "--trainer.max_epochs", "1", env=ONE_THREAD)
    last = run / "checkpoints" / "last.ckpt"
    before = digest(last)
    refused = jedi_limited(*fit, "--ckpt_path", "last")
    assert refused.returncode == 1 and "Traceback" not in refused.stderr
    assert refused.stderr.splitlines()[-1] == (f"jedi fit: error: {last}: cannot write the checkpoint (File too large); "
                                               f"the previous one is unchanged{HINT}")
    assert digest(last) == before and sorted(p.name for p in last.parent.iterdir()) == ["last.ckpt"]  # no temp file
    jedi(*fit, "--ckpt_path", "last", env=ONE_THREAD)
    checkpoint = torch.load(last, weights_only=True)  # written at the end of the second epoch (0-based 1)
    assert checkpoint["epoch"] == 1 and checkpoint["OnlineReplayDataModule"]["replay"]["n_steps"] == 120
    assert csv_epochs(run) == [0, 1]  # the first epoch's row survived both resumes


def test_a_replay_the_disk_cannot_grow_is_a_one_line_error(tmp_path):
    run = tmp_path / "run"
    refused = jedi_limited("fit", "--config", str(TINY), "--trainer.default_root_dir", str(run))
    assert refused.returncode == 1 and "Traceback" not in refused.stderr
    frames = run / "replay" / "frames.u8"
    message = f"jedi fit: error: {frames}: cannot grow the replay file to 3.0 MB (File too large){HINT}"
    assert refused.stderr.splitlines()[-1] == message
    assert not (run / "checkpoints").exists()
