"""A checkpoint of another game or dynamics plugin is refused at resume and at evaluation, in one line, and the
run it came from is left as it was (tests/training/tiny_catch.yaml, one epoch, in subprocesses)."""

from __future__ import annotations

from pathlib import Path

import pytest
import torch

from tests.test_fit_command import ONE_THREAD, jedi

ROOT = Path(__file__).resolve().parents[1]
TINY = ROOT / "tests" / "training" / "tiny_catch.yaml"
PIXEL = ROOT / "configs" / "ablations" / "pixel_diffusion.yaml"


def snapshot(run: Path) -> dict[str, tuple[int, int]]:
    """Every file of the run directory with its size and modification time."""
    return {str(p.relative_to(run)): (p.stat().st_size, p.stat().st_mtime_ns) for p in run.rglob("*") if p.is_file()}


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory) -> Path:
    run = tmp_path_factory.mktemp("tiny") / "run"
    jedi("fit", "--config", str(TINY), "--trainer.max_epochs", "1", "--trainer.default_root_dir", str(run), env=ONE_THREAD)
    return run


def test_the_checkpoint_records_its_game(tiny_run):
    checkpoint = torch.load(tiny_run / "checkpoints" / "last.ckpt", weights_only=True)
    assert checkpoint["OnlineReplayDataModule"]["game"] == "Catch"


@pytest.mark.parametrize(("command", "args", "message"), [
    ("fit", ("--data.game", "Breakout"), "a checkpoint of Catch, the config trains Breakout"),
    ("fit", ("--config", str(PIXEL)), "a checkpoint of the LatentDiffusion dynamics plugin, the config's is PixelDiffusion"),
    ("evaluate", ("--config", str(PIXEL)), "a checkpoint of the LatentDiffusion dynamics plugin, the config's is PixelDiffusion"),
])
def test_a_checkpoint_of_another_game_or_plugin_is_refused_and_nothing_is_touched(tiny_run, command, args, message):
    before = snapshot(tiny_run)
    ckpt = tiny_run / "checkpoints" / "last.ckpt"
    done = jedi(command, "--config", str(TINY), *args, "--trainer.default_root_dir", str(tiny_run),
                "--ckpt_path", str(ckpt), check=False, env=ONE_THREAD)
    assert done.returncode == 2 and "Traceback" not in done.stderr
    assert done.stderr.startswith(f"jedi {command}: error: {ckpt}: {message}") and done.stderr.count("\n") == 1
    assert snapshot(tiny_run) == before


def test_evaluate_by_name_checks_the_plugin_too(tiny_run):
    done = jedi("evaluate", "--config", str(TINY), "--config", str(PIXEL), "--trainer.default_root_dir", str(tiny_run),
                "--ckpt_path", "last", "--episodes", "1", check=False, env=ONE_THREAD)
    assert done.returncode == 2 and "Traceback" not in done.stderr
    last = tiny_run / "checkpoints" / "last.ckpt"
    assert done.stderr.strip().splitlines() == [
        f"jedi evaluate: error: {last}: a checkpoint of the LatentDiffusion dynamics plugin, the config's is PixelDiffusion "
        "(model.dynamics.class_path)"]


def test_ckpt_path_last_is_checked_too(tiny_run):
    before = snapshot(tiny_run)
    done = jedi("fit", "--config", str(TINY), "--data.game", "Breakout", "--trainer.default_root_dir", str(tiny_run),
                "--ckpt_path", "last", check=False, env=ONE_THREAD)
    assert done.returncode == 2 and "Traceback" not in done.stderr
    last = tiny_run / "checkpoints" / "last.ckpt"
    assert done.stderr.strip().splitlines() == [f"jedi fit: error: {last}: a checkpoint of Catch, the config trains Breakout"]
    assert snapshot(tiny_run) == before
