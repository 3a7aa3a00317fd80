"""A checkpoint of another game or dynamics plugin is refused at resume and at evaluation, in one line, and the
run it came from is left as it was (a copy of the shared tiny Catch run; the commands run in this process)."""

from __future__ import annotations

from pathlib import Path

import pytest
import torch

from tests.helpers import ROOT, TINY_CATCH

TINY = TINY_CATCH
PIXEL = ROOT / "configs" / "ablations" / "pixel_diffusion.yaml"


def snapshot(run: Path) -> dict[str, tuple[int, int]]:
    """Every file of the run directory with its size and modification time."""
    return {str(p.relative_to(run)): (p.stat().st_size, p.stat().st_mtime_ns) for p in run.rglob("*") if p.is_file()}


@pytest.fixture
def tiny_run(tiny_catch_run, copy_run) -> Path:
    """A copy of the shared tiny Catch run."""
    return copy_run(tiny_catch_run)


def test_the_checkpoint_records_its_game(tiny_run):
    checkpoint = torch.load(tiny_run / "checkpoints" / "last.ckpt", weights_only=True)
    assert checkpoint["OnlineReplayDataModule"]["game"] == "Catch"


@pytest.mark.parametrize(("command", "args", "message"), [
    ("fit", ("--data.game", "Breakout"), "a checkpoint of Catch, the config trains Breakout"),
    ("fit", ("--config", str(PIXEL)), "a checkpoint of the LatentDiffusion dynamics plugin, the config's is PixelDiffusion"),
    ("evaluate", ("--config", str(PIXEL)), "a checkpoint of the LatentDiffusion dynamics plugin, the config's is PixelDiffusion"),
])
def test_a_checkpoint_of_another_game_or_plugin_is_refused_and_nothing_is_touched(tiny_run, command, args, message,
                                                                                  jedi_main):
    before = snapshot(tiny_run)
    ckpt = tiny_run / "checkpoints" / "last.ckpt"
    done = jedi_main(command, "--config", str(TINY), *args, "--trainer.default_root_dir", str(tiny_run),
                     "--ckpt_path", str(ckpt))
    assert done.returncode == 2 and "Traceback" not in done.stderr
    assert done.stderr.startswith(f"jedi {command}: error: {ckpt}: {message}") and done.stderr.count("\n") == 1
    assert snapshot(tiny_run) == before


def test_evaluate_by_name_checks_the_plugin_too(tiny_run, jedi_main):
    done = jedi_main("evaluate", "--config", str(TINY), "--config", str(PIXEL), "--trainer.default_root_dir", str(tiny_run),
                     "--ckpt_path", "last", "--episodes", "1")
    assert done.returncode == 2 and "Traceback" not in done.stderr
    last = tiny_run / "checkpoints" / "last.ckpt"
    assert done.stderr.strip().splitlines() == [
        f"jedi evaluate: error: {last}: a checkpoint of the LatentDiffusion dynamics plugin, the config's is PixelDiffusion "
        "(model.dynamics.class_path)"]


def test_ckpt_path_last_is_checked_too(tiny_run, jedi_main):
    before = snapshot(tiny_run)
    done = jedi_main("fit", "--config", str(TINY), "--data.game", "Breakout", "--trainer.default_root_dir", str(tiny_run),
                     "--ckpt_path", "last")
    assert done.returncode == 2 and "Traceback" not in done.stderr
    last = tiny_run / "checkpoints" / "last.ckpt"
    assert done.stderr.strip().splitlines() == [f"jedi fit: error: {last}: a checkpoint of Catch, the config trains Breakout"]
    assert snapshot(tiny_run) == before


def test_resuming_last_without_a_checkpoint_is_announced_as_a_fresh_start(tmp_path):
    from jedi.run.compatibility import fresh_start_notice

    run = tmp_path / "run"
    notice = fresh_start_notice("last", run)  # a directory that does not exist (mistyped), or a run killed early
    assert notice == f"--ckpt_path last: no checkpoint in {run / 'checkpoints'}: the fit starts from the beginning"
    (run / "checkpoints").mkdir(parents=True)
    (run / "checkpoints" / "epoch0010.ckpt").write_bytes(b"")
    assert fresh_start_notice("last", run) is not None  # only last.ckpt is what `last` resumes
    (run / "checkpoints" / "last.ckpt").write_bytes(b"")
    assert fresh_start_notice("last", run) is None
    assert fresh_start_notice(None, tmp_path / "elsewhere") is None and fresh_start_notice("best", tmp_path) is None


def test_a_checkpoint_file_s_model_values_replacing_the_command_line_s_are_named(tiny_run, jedi_main):
    ckpt = tiny_run / "checkpoints" / "last.ckpt"
    done = jedi_main("fit", "--config", str(TINY), "--trainer.default_root_dir", str(tiny_run), "--ckpt_path", str(ckpt),
                     "--model.actor_critic.lam", "0.5")
    assert done.returncode == 0, done.stderr
    notices = [line for line in done.stderr.splitlines() if "replace the config's" in line]
    assert notices == [f"jedi fit: {ckpt}: the checkpoint's model hyperparameters replace the config's: "
                       "model.actor_critic.lam = 0.95 (the config's: 0.5)"]
    again = jedi_main("fit", "--config", str(TINY), "--trainer.default_root_dir", str(tiny_run), "--ckpt_path", str(ckpt))
    assert "replace the config's" not in again.stderr  # the same values: nothing to say


def test_replaced_values_name_the_changed_leaves_only():
    from jedi.cli.lightning_private import replaced_values

    config = {"actor_critic": {"lam": 0.5, "horizon": 5}, "dynamics": {"class_path": "a.B", "init_args": {"c": [1]}}}
    merged = {"actor_critic": {"lam": 0.95, "horizon": 5}, "dynamics": {"class_path": "a.b.B", "init_args": {"c": [2]}}}
    assert replaced_values(config, merged) == ["model.actor_critic.lam = 0.95 (the config's: 0.5)",
                                               "model.dynamics.init_args.c = [2] (the config's: [1])"]
    assert replaced_values(config, config) == []
