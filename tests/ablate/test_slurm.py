"""`jedi ablate --launcher slurm` through a real one-node Slurm on this machine (tools/faults/slurm_local.py: munged,
slurmctld, slurmd), and through submitit's local executor where there is no Slurm; real `jedi fit` cells on ALE
Breakout (configs/debug.yaml). CI installs Slurm and sets JEDI_REQUIRE_SLURM=1, so there the Slurm tests cannot skip."""

from __future__ import annotations

import importlib.util
import os
import subprocess
import time

import pytest

from tests.helpers import (
    FIT_ARGS,
    ROOT,
    TWO_EPOCHS,
    ablate_argv,
    assert_finished_with_their_methods,
    fit_headers,
    runs,
)
from tools.faults import slurm_local  # the one-node cluster

SLURM_ARGS = ("--launcher", "slurm", "--gpus-per-cell", "0", "--cpus-per-cell", "1")


@pytest.fixture(scope="module")
def slurm(tmp_path_factory) -> dict[str, str]:
    """The environment of a client of a one-node Slurm cluster started for these tests (stopped after them)."""
    reason = slurm_local.unavailable()
    if reason is None and importlib.util.find_spec("submitit") is None:
        reason = 'submitit is not installed (pip install -e ".[slurm]")'
    if reason:
        if os.environ.get("JEDI_REQUIRE_SLURM") == "1":
            pytest.fail(f"JEDI_REQUIRE_SLURM=1 but {reason}")
        pytest.skip(reason)
    directory = tmp_path_factory.mktemp("slurm")
    conf = slurm_local.start(directory)
    yield {**os.environ, "SLURM_CONF": str(conf)}
    slurm_local.stop(directory)


def squeue(env: dict[str, str]) -> dict[str, str]:
    """Every job (array task) in the queue and its state."""
    out = subprocess.run(["squeue", "--noheader", "--array", "--format=%i|%T"], env=env, capture_output=True, text=True,
                         check=True)
    return dict(line.split("|") for line in out.stdout.split())


def wait_for(condition, timeout_s: float, what: str) -> None:
    """Poll `condition` until it holds, or fail naming `what`."""
    deadline = time.monotonic() + timeout_s
    while not condition():
        assert time.monotonic() < deadline, f"timed out waiting for {what}"
        time.sleep(0.5)


@pytest.mark.cluster
def test_a_slurm_sweep_requeues_a_preempted_cell_which_resumes_from_last_ckpt(tmp_path, slurm):
    out = tmp_path / "grid"
    jedi_run, other_run = runs(out)["jedi"], runs(out)["variant_b"]
    sweep = subprocess.Popen(ablate_argv(out, *SLURM_ARGS, fit_args=TWO_EPOCHS), cwd=ROOT, env=slurm, text=True,
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    wait_for(lambda: (jedi_run / "checkpoints" / "last.ckpt").exists() or sweep.poll() is not None, 900, "a last.ckpt")
    assert sweep.poll() is None and not (jedi_run / "scores.json").exists(), "the jedi cell should be mid-run"
    jobs = squeue(slurm)
    assert len(jobs) == 2 and set(jobs.values()) == {"RUNNING"}, jobs  # one job array, one task a cell
    job = min(jobs)  # task 0 of the array: the grid's first cell, jedi
    # what Slurm sends a job before preempting it or at its time limit (#SBATCH --signal=USR2@90, set by submitit)
    subprocess.run(["scancel", "--signal=USR2", job], env=slurm, check=True)
    wait_for(lambda: squeue(slurm).get(job) == "PENDING", 120, f"job {job} requeued")
    # Slurm holds a requeued job for 120 s (its begin time); release it now, as an administrator can
    subprocess.run(["scontrol", "update", f"JobId={job}", "StartTime=now"], env=slurm, check=True)
    stdout, stderr = sweep.communicate(timeout=900)
    assert sweep.returncode == 0, stderr[-3000:]
    assert_finished_with_their_methods(out, epochs=2)
    headers = fit_headers(jedi_run)
    assert len(headers) == 2 and "fresh start" in headers[0]
    assert "resume" in headers[1] and f"--ckpt_path {jedi_run}/checkpoints/last.ckpt" in headers[1]
    assert len(fit_headers(other_run)) == 1
    job_log = (out / ".submitit" / f"{job}_0_log.out").read_text()
    assert "this job is preempted" in job_log and f"Requeued job {job}" in job_log
    assert "requeued 1x" in stdout and "jedi ablate: 2 cells: 0 running, 0 pending, 2 done, 0 failed" in stdout
    again = subprocess.run(ablate_argv(out, *SLURM_ARGS, fit_args=TWO_EPOCHS), cwd=ROOT, env=slurm, text=True,
                           capture_output=True, timeout=600)
    assert again.returncode == 0 and "0 done, 0 failed, 2 skipped(done)" in again.stdout, again.stderr[-3000:]
    assert not squeue(slurm), "a rerun over finished cells submits nothing"


@pytest.mark.cluster
def test_cells_per_gpu_puts_k_cells_in_one_job_with_k_times_the_cpus_and_memory(tmp_path, slurm):
    out = tmp_path / "grid"
    args = ("--launcher", "slurm", "--cells-per-gpu", "2", "--cpus-per-cell", "1", "--mem", "1G",
            "--sbatch=--comment=jedi-test", "--time", "0:30:00")
    done = subprocess.run(ablate_argv(out, *args, fit_args=FIT_ARGS), cwd=ROOT, env=slurm, text=True, capture_output=True,
                          timeout=900)
    assert done.returncode == 0, done.stderr[-3000:]
    assert_finished_with_their_methods(out)
    scripts = list((out / ".submitit").glob("*_submission.sh"))
    assert len(scripts) == 1
    script = scripts[0].read_text()
    for line in ("#SBATCH --cpus-per-task=2", "#SBATCH --mem=2048M", "#SBATCH --comment=jedi-test",
                 "#SBATCH --time=30"):
        assert line in script, script
    assert "--gpus-per-node" not in script  # the node has no GPU (sinfo's gres), so neither does the job
    fits = [header for run in runs(out).values() for header in fit_headers(run)]
    assert len(fits) == 2 and all("OMP_NUM_THREADS=1" in header for header in fits)


@pytest.mark.cluster
def test_submitits_local_executor_runs_the_same_jobs_without_slurm(tmp_path):
    pytest.importorskip("submitit")
    out = tmp_path / "grid"
    done = subprocess.run(ablate_argv(out, *SLURM_ARGS, "--slurm-executor", "local", fit_args=FIT_ARGS), cwd=ROOT,
                          text=True, capture_output=True, timeout=900)
    assert done.returncode == 0, done.stderr[-3000:]
    assert_finished_with_their_methods(out)
    assert len(list((out / ".submitit").glob("*_result.pkl"))) == 2  # two jobs, each with its result
    assert "jedi ablate: 2 cells: 0 running, 0 pending, 2 done, 0 failed" in done.stdout


def refused(out, *args: str) -> list[str]:
    """`jedi ablate ARGS` that must be refused with exit status 2: its stderr's lines."""
    done = subprocess.run(ablate_argv(out, *args), cwd=ROOT, text=True, capture_output=True, timeout=300)
    assert done.returncode == 2, (args, done.stderr[-3000:])
    return done.stderr.strip().splitlines()


def test_slurm_options_are_checked_before_anything_is_submitted(tmp_path):
    pytest.importorskip("submitit")  # without it, `--launcher slurm` stops first at the missing extra (test_grid.py)
    out = tmp_path / "grid"
    for args, error in [(("--time", "soon"), "--time 'soon': expected minutes or a Slurm time"),
                        (("--mem", "lots"), "--mem 'lots': expected a size like 16G"),
                        (("--sbatch", "account=lab"), "--sbatch 'account=lab': expected a long sbatch option"),
                        (("--cpus-per-cell", "1.5"), "--cpus-per-cell 1.5: Slurm gives whole CPUs"),
                        (("--gpus-per-cell", "0.3"), "--gpus-per-cell 0.3: expected 0, 1 or 1/K")]:
        lines = refused(out, "--launcher", "slurm", *args)
        assert len(lines) == 1 and lines[0].startswith(f"jedi ablate: error: {error}"), (args, lines)
    assert not out.exists()


def test_options_of_another_launcher_are_refused_with_or_without_submitit(tmp_path):
    out = tmp_path / "grid"
    lines = refused(out, "--launcher", "slurm", "--max-parallel", "2")
    assert len(lines) == 1 and lines[0].startswith("jedi ablate: error: --max-parallel is a --launcher local option"), lines
    lines = refused(out, "--partition", "gpu")
    assert len(lines) == 1 and lines[0].startswith("jedi ablate: error: --partition is a --launcher slurm option"), lines
    assert not out.exists()
