"""JEDI learns Catch (slow: ~31 minutes on 2 CPU cores): a shortened configs/catch.yaml run, as a user runs it."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

@pytest.mark.slow
def test_jedi_learns_catch_in_50_epochs(tmp_path):
    run = tmp_path / "catch"
    done = subprocess.run(
        [sys.executable, "-m", "jedi", "fit", "--config", str(ROOT / "configs" / "catch.yaml"), "--seed_everything", "1",
         "--trainer.max_epochs", "50", "--collector.budget", "5400", "--trainer.default_root_dir", str(run)],
        cwd=ROOT, capture_output=True, text=True, timeout=3000)
    assert done.returncode == 0, done.stderr[-3000:]
    scores = json.loads((run / "scores.json").read_text())
    assert len(scores["episode_returns"]) == 100 and scores["env_steps"] == 5400
    # random play scores about -0.6 (one catch in five); 0.0 is one catch in two. Seed 1's 70-epoch run evaluated
    # to 0.64 at its epoch-50 checkpoint, the run this test makes (docs/catch.md)
    assert scores["mean_return"] >= 0.0
