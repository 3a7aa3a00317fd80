"""JEDI learns Catch (slow: about 20 minutes alone on a 2-core Xeon @ 2.60GHz, 58 on one @ 2.00GHz, docs/catch.md):
configs/catch.yaml as committed, as a user runs it.

The seed is 1 unless JEDI_CATCH_SEED names another (docs/catch.md: every seed tried clears the bar).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

ROOT = Path(__file__).resolve().parents[1]
CONFIG = ROOT / "configs" / "catch.yaml"
SEED = os.environ.get("JEDI_CATCH_SEED", "1")
BAR = 0.8  # docs/catch.md: the committed config's seeds evaluate to at least this (100 test episodes)


@pytest.mark.slow
def test_the_committed_catch_config_learns_catch(tmp_path):
    run = tmp_path / "catch"
    done = subprocess.run(
        [sys.executable, "-m", "jedi", "fit", "--config", str(CONFIG), "--seed_everything", SEED,
         "--trainer.default_root_dir", str(run)],
        cwd=ROOT, capture_output=True, text=True, timeout=7200)
    assert done.returncode == 0, done.stderr[-3000:]
    scores = json.loads((run / "scores.json").read_text())
    config = yaml.safe_load(CONFIG.read_text())
    assert len(scores["episode_returns"]) == 100 and scores["env_steps"] == config["collector"]["budget"]
    # random play scores about -0.6 (one catch in five); 0.8 is nine catches in ten
    assert scores["mean_return"] >= BAR
