"""`jedi ablate --retries N`: the local launcher starts a cell whose fit was killed again, resuming from last.ckpt."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

import pytest

from jedi.ablate import local
from jedi.ablate.command import main
from jedi.ablate.grid import expand_grid
from jedi.ablate.ray_launcher import RayOptions
from jedi.ablate.table import Status
from tests.helpers import ABLATE_CONFIGS, ROOT, TINY_ATARI, fit_headers
from tools.faults.ablate_load import fit_pids  # the fits under a path, found through /proc

HERE = ABLATE_CONFIGS
TINY = TINY_ATARI  # 90 env steps, then 30 an epoch; seconds an epoch
# Four epochs (90 + 3 x 30 = 180 env steps, the whole budget): after the first last.ckpt three epochs and the final
# evaluation are left, so the kill lands mid-run even on a fast machine.
FIT_ARGS = ["--", "--trainer.max_epochs", "4", "--collector.budget", "180"]


def fake_start(exits: list[str]):
    """A start_cell whose Nth process ends as `exits[N]` says: `kill` (SIGKILL itself), `exit 1`, or `done` (scores.json)."""
    started: list[str] = []

    def start(cell, extra, env):
        how = exits[len(started)]
        started.append(how)
        code = {"kill": "import os, signal; os.kill(os.getpid(), signal.SIGKILL)", "exit 1": "raise SystemExit(1)",
                "done": f"import os; os.makedirs({str(cell.run_dir)!r}, exist_ok=True); open({str(cell.scores)!r}, 'w')"}[how]
        return subprocess.Popen([sys.executable, "-c", code], start_new_session=True)

    start.started = started
    return start


class Labels:
    """A display that records every label the cell had."""

    def __init__(self, statuses: dict) -> None:
        self.statuses, self.seen = statuses, []

    def refresh(self) -> None:
        self.seen += [s.label for s in self.statuses.values() if s.label not in self.seen]


@pytest.mark.parametrize(("exits", "retries", "label"), [
    (["kill", "done"], 1, "done (after 1 retry)"),
    (["kill", "kill"], 1, "failed (exit -9 after 1 retry)"),
    (["kill"] * 4, None, "failed (exit -9 after 3 retries)"),  # the default, as Ray's
    (["kill"], 0, "failed (exit -9)"),
    (["exit 1"], 3, "failed (exit 1)"),  # a fit that exits is not retried, as on Ray
])
def test_a_killed_fit_is_started_again_up_to_n_times(tmp_path, monkeypatch, exits, retries, label):
    cell = expand_grid(("jedi",), ("Breakout",), (1,), out=tmp_path, base=TINY, configs_dir=HERE)[0]
    monkeypatch.setenv("CUDA_VISIBLE_DEVICES", "")
    monkeypatch.setattr(local, "POLL_S", 0.05)
    start = fake_start(exits)
    monkeypatch.setattr(local, "start_cell", start)
    statuses = {cell: Status()}
    display = Labels(statuses)
    local.run_local(statuses, [], display, 1, **({} if retries is None else {"retries": retries}))
    assert start.started == exits and statuses[cell].label == label
    if len(exits) > 1:
        assert "pending (exit -9, retry 1/" in " ".join(display.seen) and "running (retry 1/" in " ".join(display.seen)
    assert local.RETRIES == RayOptions().max_retries == 3


@pytest.mark.parametrize(("value", "message"), [
    ("-1", "--retries -1: must be >= 0"),
    ("one", "argument --retries: invalid int value: 'one'"),
    ("1.5", "argument --retries: invalid int value: '1.5'"),
])
def test_bad_retries_are_one_line_exit_2(tmp_path, capsys, value, message):
    argv = ["--variants", "jedi", "--games", "Breakout", "--seeds", "1", "--base", str(TINY), "--out", str(tmp_path / "out")]
    assert main([*argv, "--retries", value]) == 2
    assert capsys.readouterr().err == f"jedi ablate: error: {message}\n"
    assert main([*argv, "--launcher", "ray", "--retries", "1"]) == 2
    assert capsys.readouterr().err == "jedi ablate: error: --retries is a --launcher local option\n"
    assert not (tmp_path / "out").exists()


@pytest.mark.soak
@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="finds the fits through /proc")
@pytest.mark.parametrize("retries", [1, 0])
def test_a_local_cell_whose_fit_is_killed_resumes_from_last_ckpt_with_retries(tmp_path, retries):
    out = tmp_path / "grid"
    killed, other = out / "jedi" / "Breakout-seed1", out / "variant_b" / "Breakout-seed1"
    argv = [sys.executable, "-m", "jedi", "ablate", "--variants", "jedi,variant_b", "--games", "Breakout", "--seeds", "1",
            "--base", str(TINY), "--configs-dir", str(HERE), "--out", str(out), "--retries", str(retries), *FIT_ARGS]
    sweep = subprocess.Popen(argv, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 600
    while not (killed / "checkpoints" / "last.ckpt").exists() and sweep.poll() is None and time.monotonic() < deadline:
        time.sleep(0.05)
    fits = fit_pids(killed)
    assert len(fits) == 1 and sweep.poll() is None, "the jedi cell should be running after its first epoch"
    os.kill(fits[0], signal.SIGKILL)  # as the OOM killer would
    assert not (killed / "scores.json").exists()
    stdout, stderr = sweep.communicate(timeout=600)
    headers = fit_headers(killed)
    assert "fresh start" in headers[0] and len(fit_headers(other)) == 1 and (other / "scores.json").is_file()
    if retries:
        assert sweep.returncode == 0, stderr[-3000:]
        assert len(headers) == 2 and "resume" in headers[1] and f"--ckpt_path {killed}/checkpoints/last.ckpt" in headers[1]
        assert json.loads((killed / "scores.json").read_text())["env_steps"] == 180
        assert "pending (exit -9, retry 1/1 next)" in stdout and "done (after 1 retry)" in stdout
        assert "jedi ablate: 2 cells: 0 running, 0 pending, 2 done, 0 failed" in stdout
    else:
        assert sweep.returncode == 1 and len(headers) == 1 and not (killed / "scores.json").exists()
        assert f"failed (exit -9): jedi/Breakout-seed1, see {killed / 'fit.log'}" in stdout
        assert "1 done, 1 failed" in stdout and stdout.rstrip().endswith("jedi ablate: exit status 1")
