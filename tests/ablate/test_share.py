"""Cells sharing GPUs (`--cells-per-gpu`, `--gpus-per-cell`), the Slurm options' parsing, and a fit's share of the
machine (`jedi.run.resources`): no training, no Slurm."""

from __future__ import annotations

import sys
from pathlib import Path
from types import SimpleNamespace

import pytest

from jedi.ablate import local, slurm_launcher
from jedi.ablate.grid import GridError
from jedi.ablate.share import CONTEXT_HEADROOM, GpuShare, gpu_share
from jedi.ablate.slurm_launcher import fit_env, parse_mem, parse_sbatch, parse_time
from jedi.ablate.table import DONE, FAILED, Status
from jedi.run.resources import GPU_MEMORY_ENV, gpu_memory_fraction
from tests.helpers import Recorder, cells, finish


@pytest.mark.parametrize(("gpus_per_cell", "cells_per_gpu", "expected"), [
    (None, None, GpuShare(1)), (None, 3, GpuShare(3)), (0.5, None, GpuShare(2, gpus=True)),
    (0.25, 4, GpuShare(4, gpus=True)), (1 / 3, None, GpuShare(3, gpus=True)), (0.333, None, GpuShare(3, gpus=True)),
    (1, None, GpuShare(1, gpus=True)), (0, None, GpuShare(1, gpus=False))])
def test_the_gpu_share_of_a_cell(gpus_per_cell, cells_per_gpu, expected):
    assert gpu_share(gpus_per_cell, cells_per_gpu) == expected


@pytest.mark.parametrize(("gpus_per_cell", "cells_per_gpu", "error"), [
    (2, None, "expected 0, 1 or 1/K"), (0.3, None, "expected 0, 1 or 1/K"), (0.5, 3, "disagree"),
    (0, 2, "without a GPU"), (None, 0, "--cells-per-gpu 0: must be >= 1")])
def test_a_share_that_is_not_0_1_or_1_over_k_is_refused(gpus_per_cell, cells_per_gpu, error):
    with pytest.raises(GridError, match=error):
        gpu_share(gpus_per_cell, cells_per_gpu)


def test_cells_on_one_gpu_each_get_their_part_of_its_memory_and_cells_without_a_gpu_see_none():
    assert GpuShare(1).env() == {}
    assert GpuShare(4).env() == {GPU_MEMORY_ENV: f"{CONTEXT_HEADROOM / 4:.4f}"}
    assert GpuShare(2).env(3) == {GPU_MEMORY_ENV: f"{CONTEXT_HEADROOM / 3:.4f}"}
    assert GpuShare(gpus=False).env() == {"CUDA_VISIBLE_DEVICES": ""}
    assert GpuShare(2, gpus=True).gpus_per_cell == 0.5 and GpuShare(gpus=False).gpus_per_cell == 0


def fraction_fit(tmp_path):
    """A start_cell whose fit records its GPU and memory fraction, runs 1 s, and finishes."""
    def start(cell, extra, env):
        code = (f"import os, time; open({str(tmp_path / cell.game)!r}, 'w').write(os.environ['CUDA_VISIBLE_DEVICES']"
                f" + '|' + os.environ.get({GPU_MEMORY_ENV!r}, '-')); time.sleep(1.0);"
                f" os.makedirs({str(cell.run_dir)!r}, exist_ok=True); open({str(cell.scores)!r}, 'w')")
        return local.subprocess.Popen([sys.executable, "-c", code], env=env)
    return start


@pytest.mark.parametrize(("max_parallel", "per_gpu"), [(None, 2), (6, 3)])
def test_the_local_launcher_puts_k_cells_on_each_gpu_each_with_its_memory_share(tmp_path, monkeypatch, max_parallel, per_gpu):
    games = "Breakout,Pong,Boxing,Freeway,Kangaroo,Krull"
    grid = cells(tmp_path, variants="jedi", games_=games)
    monkeypatch.setenv("CUDA_VISIBLE_DEVICES", "3,5")
    monkeypatch.setattr(local, "start_cell", fraction_fit(tmp_path))
    statuses = {cell: Status() for cell in grid}
    display = Recorder(statuses)
    local.run_local(statuses, [], display, max_parallel, GpuShare(2))
    assert all(s.state == DONE for s in statuses.values())
    assert max(display.running) == (max_parallel or 4)  # 2 GPUs x 2 cells, or all 6 when asked
    seen = [(tmp_path / game).read_text().split("|") for game in games.split(",")]
    assert {gpu for gpu, _ in seen} == {"3", "5"}
    assert {fraction for _, fraction in seen} == {f"{CONTEXT_HEADROOM / per_gpu:.4f}"}


def test_no_gpu_cells_are_hidden_from_the_gpus(tmp_path, monkeypatch):
    grid = cells(tmp_path, variants="jedi", games_="Breakout,Pong")
    monkeypatch.setenv("CUDA_VISIBLE_DEVICES", "3,5")
    monkeypatch.setattr(local, "start_cell", fraction_fit(tmp_path))
    statuses = {cell: Status() for cell in grid}
    local.run_local(statuses, [], Recorder(statuses), None, GpuShare(gpus=False))
    assert [(tmp_path / g).read_text() for g in ("Breakout", "Pong")] == ["|-", "|-"]


@pytest.mark.parametrize(("text", "minutes"), [("90", 90), ("5:30", 6), ("12:00:00", 720), ("1:00:01", 61),
                                               ("2-00:00:00", 2880), ("1-12", 2160), ("1-0:30", 1470)])
def test_slurm_times_in_minutes(text, minutes):
    assert parse_time(text) == minutes


@pytest.mark.parametrize(("text", "mb"), [("16G", 16384), ("16GB", 16384), ("1500M", 1500), ("1500", 1500),
                                          ("0.5G", 512), ("1T", 1048576), ("2048K", 2)])
def test_slurm_memory_in_megabytes(text, mb):
    assert parse_mem(text) == mb


def test_extra_sbatch_options_become_submitits_additional_parameters():
    assert parse_sbatch(("--account=lab", "#SBATCH --qos high", "--exclusive", "--constraint=a100|h100")) == {
        "account": "lab", "qos": "high", "exclusive": True, "constraint": "a100|h100"}
    for bad in ("account=lab", "-A lab", "--", "--account="):
        with pytest.raises(GridError, match="expected a long sbatch option"):
            parse_sbatch((bad,))


def test_a_fit_in_a_slurm_job_does_not_see_slurm_and_ignores_its_preemption_signal(monkeypatch):
    monkeypatch.setenv("SLURM_JOB_ID", "12")
    monkeypatch.setenv("SLURM_NTASKS", "1")
    monkeypatch.setenv("SUBMITIT_EXECUTOR", "slurm")
    env = fit_env(3, {"CUDA_VISIBLE_DEVICES": "0"})
    assert not [k for k in env if k.startswith(("SLURM_", "SUBMITIT_"))]  # Lightning would take it for a Slurm task
    assert env["OMP_NUM_THREADS"] == "3" and env["CUDA_VISIBLE_DEVICES"] == "0" and env["JEDI_IGNORE_SIGNALS"] == "SIGUSR2"


@pytest.mark.parametrize(("given", "expected"), [(None, None), ("", None), ("0.475", 0.475), ("1", 1.0)])
def test_the_gpu_memory_fraction_a_fit_takes(monkeypatch, given, expected):
    monkeypatch.delenv(GPU_MEMORY_ENV, raising=False)
    if given is not None:
        monkeypatch.setenv(GPU_MEMORY_ENV, given)
    assert gpu_memory_fraction() == expected


@pytest.mark.parametrize("bad", ["0", "1.5", "half", "-0.2"])
def test_a_bad_gpu_memory_fraction_is_refused(monkeypatch, bad):
    monkeypatch.setenv(GPU_MEMORY_ENV, bad)
    with pytest.raises(ValueError, match=f"{GPU_MEMORY_ENV}='{bad}'"):
        gpu_memory_fraction()


class FakeJob:
    """A submitit job stand-in (the driver's bookkeeping is tested without Slurm; the real path is test_slurm.py)."""

    def __init__(self, job_id: str, folder: Path, result: dict[str, int] | None = None) -> None:
        self.job_id, self.result_value = job_id, result
        self.paths = SimpleNamespace(result_pickle=folder / f"{job_id}.pkl", stdout=folder / f"{job_id}.out")
        self.cancelled = False

    def result(self) -> dict[str, int]:
        return self.result_value

    def cancel(self, check: bool = True) -> None:
        self.cancelled = True


def test_the_slurm_driver_follows_requeues_results_and_jobs_that_left_the_queue(tmp_path, monkeypatch):
    grid = cells(tmp_path, variants="jedi", games_="Breakout,Pong,Boxing")
    for cell in grid[:2]:
        finish(cell)
    done, requeued, lost = (FakeJob(i, tmp_path, {c.name: 0 for c in grid}) for i in ("7_0", "7_1", "7_2"))
    queue = iter([{"7_0": ("RUNNING", 0), "7_1": ("RUNNING", 0), "7_2": ("RUNNING", 0)},
                  {"7_1": ("PENDING", 1), "7_2": ("RUNNING", 0)},
                  {"7_1": ("RUNNING", 1)}])
    seen: list[dict[str, str]] = []
    monkeypatch.setattr(slurm_launcher, "queue_states", lambda ids: next(queue, {"7_1": ("RUNNING", 1)}))
    monkeypatch.setattr(slurm_launcher, "POLL_S", 0.0)
    monkeypatch.setattr(slurm_launcher, "GONE_GRACE_S", 0.0)
    statuses = {cell: Status() for cell in grid}
    display = SimpleNamespace(refresh=lambda: seen.append({c.game: s.label for c, s in statuses.items()}))
    jobs = [slurm_launcher.Tracked(job, (cell,)) for job, cell in zip((done, requeued, lost), grid, strict=True)]
    done.paths.result_pickle.write_bytes(b"")  # job 7_0 ends at once
    original = display.refresh

    def refresh() -> None:
        original()
        if len(seen) == 3:
            requeued.paths.result_pickle.write_bytes(b"")  # 7_1 ends after its requeue
    display.refresh = refresh
    slurm_launcher.wait(jobs, statuses, display, slurm=True)
    assert seen[0]["Pong"] == "running (job 7_1)" and seen[1]["Pong"] == "pending (job 7_1 pending, requeued 1x)"
    assert seen[2]["Pong"] == "running (job 7_1, requeued 1x)"
    assert [statuses[c].label for c in grid[:2]] == ["done", "done"]
    assert statuses[grid[2]].state == FAILED and "job 7_2 left the queue without a result" in statuses[grid[2]].detail
