"""A repeated `jedi fit` never overwrites a run by habit, and `jedi evaluate` of a checkpoint keeps the run's score."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import pytest

from tests.helpers import ONE_THREAD, TINY_CATCH, TINY_CATCH_EVALUATED, jedi

EVALUATE = ("--episodes", "2", "--num_envs", "2")


def tree_digest(root: Path) -> dict[str, str]:
    """Every file under `root` (relative path) -> the SHA-256 of its bytes."""
    return {str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest() for p in sorted(root.rglob("*"))
            if p.is_file()}


@pytest.fixture
def finished(tiny_catch_run, copy_run) -> Path:
    """tiny Catch fitted 2 epochs with a final evaluation (scores.json) and a checkpoint every epoch: a copy."""
    return copy_run(tiny_catch_run)


def test_a_repeated_fit_is_refused_in_one_line_and_leaves_the_run_byte_identical(finished, jedi_main):
    before = tree_digest(finished)
    done = jedi_main("fit", "--config", str(TINY_CATCH), "--trainer.default_root_dir", str(finished))
    assert done.returncode == 2
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1, done.stderr
    line = lines[0]
    assert line.startswith(f"jedi fit: error: {finished} already holds a run (Catch, finished (scores.json); ")
    assert "epoch 2 of 2, 120 of 120 env steps (last.ckpt)" in line
    assert "--ckpt_path last" in line and "--overwrite true" in line
    assert tree_digest(finished) == before


def test_a_run_killed_before_its_first_checkpoint_starts_over_without_asking(tmp_path):
    run = tmp_path / "run"
    (run / "replay").mkdir(parents=True)
    (run / "replay" / "frames.u8").write_bytes(b"\0" * 64)  # what a fit killed in its first epoch leaves
    jedi("fit", "--config", str(TINY_CATCH), "--trainer.default_root_dir", str(run), "--trainer.max_epochs", "1",
         env=ONE_THREAD)
    assert (run / "checkpoints" / "last.ckpt").is_file()


def test_overwrite_starts_the_run_over(finished, tiny_catch_run):
    run = finished  # a copy of the shared run: epoch0001.ckpt, epoch0002.ckpt, last.ckpt, scores.json
    (run / "scores_epoch0001.json").write_text("{}")  # an evaluation of a checkpoint the fresh run replaces
    (run / "notes.txt").write_text("mine")
    jedi("fit", "--config", str(TINY_CATCH), *TINY_CATCH_EVALUATED, "--trainer.default_root_dir", str(run),
         "--overwrite", "true", env=ONE_THREAD)
    assert [p.name for p in (run / "checkpoints").glob("*.ckpt")] == ["last.ckpt"]  # the first run's epochNNNN.ckpt went
    assert json.loads((run / "scores.json").read_text())["env_steps"] == 120
    assert not (run / "scores_epoch0001.json").exists()
    assert (run / "notes.txt").read_text() == "mine"  # what the fit did not write stays
    assert "overwrite: false" in (run / "config.yaml").read_text()  # the saved config deletes nothing when reused
    # the fresh run is the shared run again: the same seed and config give the same score
    assert json.loads((run / "scores.json").read_text())["episode_returns"] == \
        json.loads((tiny_catch_run / "scores.json").read_text())["episode_returns"]


def test_evaluating_a_checkpoint_writes_its_own_file_and_keeps_scores_json(finished):
    final = (finished / "scores.json").read_bytes()
    jedi("evaluate", "--config", str(finished / "config.yaml"), "--trainer.default_root_dir", str(finished),  # a copy's
         "--ckpt_path", "epoch0001", *EVALUATE, env=ONE_THREAD)
    assert (finished / "scores.json").read_bytes() == final
    own = json.loads((finished / "scores_epoch0001.json").read_text())
    assert own["env_steps"] == 90 and len(own["episode_returns"]) == 2  # epoch 1 had collected its 90 random steps
