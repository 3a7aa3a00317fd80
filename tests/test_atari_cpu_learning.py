"""JEDI learns a real Atari game on one CPU core (slow: up to two hours): configs/atari_cpu.yaml as committed, as a
user runs it, on one game and seed (JEDI_ATARI_GAME, JEDI_ATARI_SEED; default KungFuMaster, seed 1, which
docs/atari_cpu.md's table shows learned).

The rule is docs/atari_cpu.md's (jedi/scoring/learned.py): against both the random policy and the best constant
action, the 2.5% bootstrap quantile of the difference of mean returns exceeds 0.01 x (human - random). The
references are measured on the final evaluation's test seeds (tools/analysis/reference_policies.py).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from jedi.scoring.learned import REFERENCES, learned
from tools.analysis.reference_policies import measure_game

ROOT = Path(__file__).resolve().parents[1]

CONFIG = ROOT / "configs" / "atari_cpu.yaml"
GAME = os.environ.get("JEDI_ATARI_GAME", "KungFuMaster")
SEED = os.environ.get("JEDI_ATARI_SEED", "1")


@pytest.mark.slow
def test_the_committed_cpu_config_learns_an_atari_game(tmp_path):
    run = tmp_path / "atari"
    done = subprocess.run(
        [sys.executable, "-m", "jedi", "fit", "--config", str(CONFIG), "--data.game", GAME, "--seed_everything", SEED,
         "--trainer.default_root_dir", str(run)],
        cwd=ROOT, capture_output=True, text=True, timeout=4 * 3600, env={**os.environ, "OMP_NUM_THREADS": "1"})
    assert done.returncode == 0, done.stderr[-3000:]
    scores = json.loads((run / "scores.json").read_text())
    config = yaml.safe_load(CONFIG.read_text())
    assert len(scores["episode_returns"]) == 100 and scores["env_steps"] == config["collector"]["budget"]
    references = measure_game(GAME, episodes=100, screen=20, num_envs=8)
    verdict = learned(GAME, scores["episode_returns"], {name: references[name]["returns"] for name in REFERENCES})
    assert verdict["learned"], f"mean {scores['mean_return']}: {verdict}"
