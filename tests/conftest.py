"""Session-wide fixtures: runs that many tests read (a debug Breakout fit, tiny Catch fits), each made once, the
shipped baselines and the paper's aggregates, and `jedi` commands run in this process.

A test that changes a run works on its own copy (`copy_run`); the others read the shared directory.
"""

from __future__ import annotations

import importlib
import shutil
import subprocess
from pathlib import Path

import pytest

from jedi.games import read_data_csv
from jedi.scoring.io import load_baselines
from jedi.scoring.scores import MethodScores
from jedi.scoring.subsets import Split, derive_split
from tests.helpers import DEBUG, ONE_THREAD, TINY_CATCH, TINY_CATCH_RUN, Done, jedi


@pytest.fixture(scope="session")
def debug_run(tmp_path_factory) -> tuple[Path, subprocess.CompletedProcess]:
    """configs/debug.yaml fitted on real Breakout (2 epochs, 2 test episodes), and what `jedi fit` printed."""
    run = tmp_path_factory.mktemp("debug") / "run"
    return run, jedi("fit", "--config", str(DEBUG), "--trainer.default_root_dir", str(run))


@pytest.fixture(scope="session")
def tiny_catch_run(tmp_path_factory) -> Path:
    """tests/training/tiny_catch.yaml fitted on one thread (2 epochs, 120 env steps) with the diagnostics, a checkpoint
    and an evaluation every epoch, progress lines (kept in stdout.txt) and a final evaluation (scores.json)."""
    run = tmp_path_factory.mktemp("tiny_catch") / "run"
    done = jedi("fit", "--config", str(TINY_CATCH), *TINY_CATCH_RUN, "--trainer.default_root_dir", str(run), env=ONE_THREAD)
    (run / "stdout.txt").write_text(done.stdout)
    return run


@pytest.fixture(scope="session")
def plain_tiny_catch_run(tmp_path_factory) -> Path:
    """The shared tiny Catch run without the diagnostics and the evaluations during training: the same weights."""
    run = tmp_path_factory.mktemp("tiny_catch_plain") / "run"
    jedi("fit", "--config", str(TINY_CATCH), *TINY_CATCH_RUN, "--diagnostics.every_n_epochs", "0",
         "--evaluation.every_n_epochs", "0", "--trainer.default_root_dir", str(run), env=ONE_THREAD)
    return run


@pytest.fixture
def copy_run(tmp_path):
    """Copy a shared run into this test's directory, for a test that changes it."""

    def copy(run: Path) -> Path:
        return Path(shutil.copytree(run, tmp_path / run.name, symlinks=True))

    return copy


@pytest.fixture
def jedi_main(capsys):
    """Run `jedi ARGS` in this process through the command's `main` (no subprocess): its exit status and output."""
    from jedi.cli.main import COMMANDS, LIGHTNING_COMMANDS

    def run(*args: str) -> Done:
        capsys.readouterr()
        module = importlib.import_module(COMMANDS[args[0]][0])
        try:
            status = module.main(list(args) if args[0] in LIGHTNING_COMMANDS else list(args[1:]))
        except SystemExit as e:  # --help and --print_config exit through the parser
            status = e.code
        out, err = capsys.readouterr()
        return Done(status, out, err)

    return run


@pytest.fixture(scope="session")
def baselines() -> dict[str, MethodScores]:
    """The seven shipped methods by name."""
    return {m.name: m for m in load_baselines()}


@pytest.fixture(scope="session")
def split() -> Split:
    """The paper's split, derived by rule."""
    return derive_split()


@pytest.fixture(scope="session")
def paper_aggregates() -> list[dict[str, str]]:
    """Rows of paper_aggregates.csv: method, subset, metric, value as printed."""
    return read_data_csv("paper_aggregates.csv")
