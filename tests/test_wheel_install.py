"""The wheel ships the configs and score tables; installed with pip into a fresh venv, `jedi` runs from anywhere (slow)."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

from jedi import __version__

ROOT = Path(__file__).resolve().parents[1]
SOURCES = ("pyproject.toml", "README.md", "jedi", "configs")  # what the build reads
TORCH = "torch==2.13.0"  # the README's pin, installed first (a CPU build where pip finds one, as on CI)


def run(command: list[str], cwd: Path | None = None, timeout: float = 900) -> subprocess.CompletedProcess:
    """Run `command` without this checkout on the path; fail with its stderr's tail."""
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV")}
    done = subprocess.run(command, cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout)
    if done.returncode != 0:
        raise AssertionError(f"{' '.join(command)} exited {done.returncode}:\n{done.stderr[-3000:]}")
    return done


@pytest.fixture(scope="module")
def wheel(tmp_path_factory) -> Path:
    """The project's wheel, built from a copy of its sources (no build/ or egg-info left in the checkout)."""
    src = tmp_path_factory.mktemp("src")
    for name in SOURCES:
        if (ROOT / name).is_dir():
            shutil.copytree(ROOT / name, src / name, symlinks=True, ignore=shutil.ignore_patterns("__pycache__"))
        else:
            shutil.copy2(ROOT / name, src / name)
    out = tmp_path_factory.mktemp("wheel")
    run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "-q", "-w", str(out), str(src)])
    return next(out.glob("jedi_mbrl-*.whl"))


def test_the_wheel_ships_every_module_config_and_score_table(wheel):
    names = set(zipfile.ZipFile(wheel).namelist())
    modules = {p.relative_to(ROOT).as_posix() for p in (ROOT / "jedi").rglob("*.py")}
    configs = {f"jedi/configs/{p.relative_to(ROOT / 'configs').as_posix()}" for p in (ROOT / "configs").rglob("*.yaml")}
    tables = {p.relative_to(ROOT).as_posix() for p in (ROOT / "jedi" / "data").glob("*.csv")}
    assert {"jedi/configs/debug.yaml", "jedi/configs/ablations/mse.yaml", "jedi/data/atari100k_tasks.csv"} <= configs | tables
    assert modules | configs | tables <= names
    assert not [n for n in names if n.startswith(("configs/", "tests/", "tools/"))]


@pytest.mark.slow
def test_the_wheel_installs_with_its_dependencies_and_runs_outside_the_checkout(wheel, tmp_path):
    venv, work = tmp_path / "venv", tmp_path / "elsewhere"
    work.mkdir()
    run([sys.executable, "-m", "venv", str(venv)])
    python, jedi = str(venv / "bin" / "python"), str(venv / "bin" / "jedi")
    run([python, "-m", "pip", "install", "-q", TORCH])
    run([python, "-m", "pip", "install", "-q", str(wheel)])
    location = run([python, "-c", "import jedi; print(jedi.__file__)"], cwd=work).stdout
    assert "site-packages" in location and str(ROOT) not in location
    assert run([jedi, "--version"], cwd=work).stdout.strip() == f"jedi-mbrl {__version__}"
    assert "DIAMOND" in run([jedi, "report", "--baselines"], cwd=work).stdout
    run([jedi, "fit", "--config", "debug.yaml", "--trainer.max_epochs", "1", "--trainer.default_root_dir", "run"], cwd=work)
    scores = json.loads((work / "run" / "scores.json").read_text())
    assert scores["game"] == "Breakout" and len(scores["episode_returns"]) == 2
    dry = run([jedi, "ablate", "--variants", "jedi,mse", "--games", "Breakout", "--seeds", "1", "--dry-run"], cwd=work)
    assert "site-packages/jedi/configs/ablations/mse.yaml" in dry.stdout
