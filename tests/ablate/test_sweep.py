"""`jedi ablate` as a user runs it: real `jedi fit` cells on ALE Breakout (configs/debug.yaml, 1 epoch), locally and on Ray."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from tests.helpers import ROOT, TWO_EPOCHS, ablate, ablate_argv, assert_finished_with_their_methods, fit_headers, runs
from tools.faults.ablate_load import fit_pids, parent  # the fits of a grid, found through /proc


def assert_rerun_skips(out: Path, *args: str) -> None:
    """A second sweep starts no fit: fit.logs unchanged, both cells skipped(done), exit status 0."""
    logs = {run: (run / "fit.log").read_text() for run in runs(out).values()}
    again = ablate(out, *args)
    assert again.returncode == 0, again.stderr[-3000:]
    assert {run: (run / "fit.log").read_text() for run in logs} == logs
    assert "0 done, 0 failed, 2 skipped(done)" in again.stdout and "Started a local Ray instance" not in again.stderr


@pytest.mark.integration
@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="finds the fits through /proc")
def test_a_local_sweep_interrupted_resumes_from_last_ckpt_then_skips_finished_cells(tmp_path):
    out = tmp_path / "grid"
    cells = list(runs(out).values())
    sweep = subprocess.Popen(ablate_argv(out, "--max-parallel", "2", fit_args=TWO_EPOCHS), cwd=ROOT, stdout=subprocess.PIPE,
                             stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 900
    # Ctrl-C at the first epoch's end of either cell: neither can have made its second epoch and evaluation yet,
    # however unevenly the load shares the cores between them.
    saved = []
    while not saved and sweep.poll() is None and time.monotonic() < deadline:
        saved = [run for run in cells if (run / "checkpoints" / "last.ckpt").exists()]
        time.sleep(0.05)
    assert saved and sweep.poll() is None, "no epoch finished in 15 minutes"
    assert len(fit_pids(out)) >= 2, "both cells should be running"
    sweep.send_signal(signal.SIGINT)
    stdout, stderr = sweep.communicate(timeout=120)
    assert sweep.returncode == 130, stderr[-3000:]
    assert "failed (interrupted)" in stdout and "jedi ablate: exit status 130" in stdout
    assert "run the same command again to resume" in stderr
    assert not fit_pids(out) and not any((run / "scores.json").exists() for run in cells)

    done = ablate(out, fit_args=TWO_EPOCHS)
    assert done.returncode == 0, done.stderr[-3000:]
    assert_finished_with_their_methods(out, epochs=2)
    headers = fit_headers(saved[0])
    assert len(headers) == 2 and "fresh start" in headers[0]
    assert "resume" in headers[1] and f"--ckpt_path {saved[0]}/checkpoints/last.ckpt" in headers[1]
    assert "jedi ablate: 2 cells: 0 running, 0 pending, 2 done, 0 failed" in done.stdout
    assert done.stdout.rstrip().endswith("jedi ablate: exit status 0")
    assert "no game of subset human_optimal is scored" in done.stderr and not (out / "report.json").exists()  # refused: exit 0
    assert_rerun_skips(out)


@pytest.mark.integration
def test_a_failed_fit_is_named_with_its_log_and_the_exit_status_is_1(tmp_path):
    out = tmp_path / "grid"
    meta = out / "jedi" / "Breakout-seed1" / "replay" / "meta.json"  # a replay of other frames: the fit fails at setup
    meta.parent.mkdir(parents=True)
    meta.write_text(json.dumps({"format_version": 1, "frame_shape": [8, 8, 1]}))
    done = subprocess.run(ablate_argv(out, variants="jedi"), cwd=ROOT, capture_output=True, text=True, timeout=600)
    log = out / "jedi" / "Breakout-seed1" / "fit.log"
    assert done.returncode == 1, done.stderr[-3000:]
    assert f"failed (exit 2): jedi/Breakout-seed1, see {log}" in done.stdout
    assert "1 failed" in done.stdout and done.stdout.rstrip().endswith("jedi ablate: exit status 1")
    assert "does not match the expected" in log.read_text() and "no finished runs to report" in done.stderr


@pytest.mark.parametrize("dry_run", [True, False])
def test_a_bad_config_is_refused_before_any_cell_starts(tmp_path, dry_run):
    out = tmp_path / "grid"
    argv = ablate_argv(out, *(["--dry-run"] if dry_run else []), fit_args=["--", "--model.actor_critic.horizn", "5"])
    done = subprocess.run(argv, cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert done.returncode == 2 and "Traceback" not in done.stderr
    assert done.stderr.strip().splitlines() == ["jedi ablate: error: variant jedi (debug.yaml + the extra arguments): "
                                                "unknown key 'horizn' in 'model.actor_critic' (did you "
                                                "mean 'horizon'?)"]
    assert not out.exists()


@pytest.mark.cluster
@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="finds the fits through /proc")
def test_a_ray_sweep_retries_a_lost_workers_cell_from_its_last_checkpoint_then_skips_finished_cells(tmp_path):
    pytest.importorskip("ray")
    out = tmp_path / "grid"
    jedi_run, other_run = runs(out)["jedi"], runs(out)["variant_b"]
    sweep = subprocess.Popen(ablate_argv(out, "--launcher", "ray", "--cpus-per-cell", "1", "--max-retries", "1",
                                         fit_args=TWO_EPOCHS),
                             cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                             env={**os.environ, "RAY_USAGE_STATS_ENABLED": "0"})
    deadline = time.monotonic() + 900
    while not (jedi_run / "checkpoints" / "last.ckpt").exists() and sweep.poll() is None and time.monotonic() < deadline:
        time.sleep(0.2)
    fits = fit_pids(jedi_run)
    assert len(fits) == 1 and sweep.poll() is None, "the jedi cell should be running after its first epoch"
    worker = parent(fits[0])  # the Ray worker running the cell's task
    os.kill(worker, signal.SIGKILL)  # the node loses the worker; Ray retries the task on another
    stdout, stderr = sweep.communicate(timeout=900)
    assert sweep.returncode == 0, stderr[-3000:]
    assert "Started a local Ray instance" in stderr
    assert_finished_with_their_methods(out, epochs=2)
    headers = fit_headers(jedi_run)
    assert len(headers) == 2 and "fresh start" in headers[0]
    assert "resume" in headers[1] and f"--ckpt_path {jedi_run}/checkpoints/last.ckpt" in headers[1]
    assert len(fit_headers(other_run)) == 1
    assert "jedi ablate: 2 cells: 0 running, 0 pending, 2 done, 0 failed" in stdout
    assert_rerun_skips(out, "--launcher", "ray")
