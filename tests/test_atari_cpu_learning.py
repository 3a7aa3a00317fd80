"""JEDI learns a real Atari game on one CPU core (slow: up to two hours): configs/atari_cpu.yaml as committed, as a
user runs it, on one game and seed (JEDI_ATARI_GAME, JEDI_ATARI_SEED; default KungFuMaster, seed 1).

The rule is docs/atari_cpu.md's: a game is clearly learned when at least 15 of the 100 final test episodes reach its
threshold (jedi/scoring/learned.py), which near-random policies reach in under 5% of episodes.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from jedi.scoring.learned import MIN_EPISODES, THRESHOLDS, episodes_at_threshold

ROOT = Path(__file__).resolve().parents[1]

CONFIG = ROOT / "configs" / "atari_cpu.yaml"
GAME = os.environ.get("JEDI_ATARI_GAME", "KungFuMaster")
SEED = os.environ.get("JEDI_ATARI_SEED", "1")


@pytest.mark.slow
@pytest.mark.xfail(reason="configs/atari_cpu.yaml is not yet shown to learn a game (docs/atari_cpu.md)", strict=False)
def test_the_committed_cpu_config_clearly_learns_an_atari_game(tmp_path):
    assert GAME in THRESHOLDS, f"JEDI_ATARI_GAME must be one of {', '.join(THRESHOLDS)}"
    run = tmp_path / "atari"
    done = subprocess.run(
        [sys.executable, "-m", "jedi", "fit", "--config", str(CONFIG), "--data.game", GAME, "--seed_everything", SEED,
         "--trainer.default_root_dir", str(run)],
        cwd=ROOT, capture_output=True, text=True, timeout=4 * 3600, env={**os.environ, "OMP_NUM_THREADS": "1"})
    assert done.returncode == 0, done.stderr[-3000:]
    scores = json.loads((run / "scores.json").read_text())
    config = yaml.safe_load(CONFIG.read_text())
    first = config["collector"]["first_epoch_min_steps"]  # trainer.max_time may stop the run before the budget
    assert len(scores["episode_returns"]) == 100 and first < scores["env_steps"] <= config["collector"]["budget"]
    reached = episodes_at_threshold(GAME, scores["episode_returns"])
    assert reached >= MIN_EPISODES, f"{reached} of 100 episodes at {THRESHOLDS[GAME]:g} or more (mean {scores['mean_return']})"
