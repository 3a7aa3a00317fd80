"""tools/gpu/check.sh: its CPU dry run (`JEDI_GPU_CHECK_CPU=1`, tiny sizes) writes every output and they parse; without
CUDA and without the dry run it stops in one line; the summary's runs-per-GPU arithmetic on a hand-written log."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import pytest
import torch

from jedi.datamodules.phases import PHASES

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = ROOT / "tools" / "gpu" / "check.sh"


def gpu_check(out: Path, **env: str) -> subprocess.CompletedProcess:
    """`bash tools/gpu/check.sh` with OUT=out, this interpreter as PYTHON, one thread, and `env` added (the dry run's
    parts have no time limits; the hour here only stops a hung run, far beyond what any CPU needs)."""
    env = {**os.environ, "OUT": str(out), "PYTHON": sys.executable, "OMP_NUM_THREADS": "1", **env}
    return subprocess.run(["bash", str(SCRIPT)], cwd=ROOT, env=env, capture_output=True, text=True, timeout=3600)


@pytest.fixture(scope="module")
def dry_run(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("gpu_check")
    done = gpu_check(out, JEDI_GPU_CHECK_CPU="1")
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]
    assert done.stdout.count("(no time limit)") == 5  # each part, whatever this CPU's speed
    return out


@pytest.mark.integration
def test_the_dry_run_writes_every_part_and_the_summary(dry_run):
    for name in ("debug", "epoch", "bench_fp32", "bench_bf16", "summary"):
        assert (dry_run / f"{name}.log").stat().st_size > 0, name
    assert (dry_run / "debug" / "checkpoints" / "last.ckpt").is_file()
    assert (dry_run / "env.txt").read_text().startswith("torch ")
    summary = json.loads((dry_run / "summary.json").read_text())
    assert summary["debug"] == {"epochs": 2, "losses_finite": True}
    epoch = summary["epoch"]
    assert epoch["losses_finite"] and epoch["epochs"] == 2
    assert set(epoch["seconds_per_update"]) == set(PHASES) and all(v > 0 for v in epoch["seconds_per_update"].values())
    assert epoch["steady_epoch_s"] == pytest.approx(epoch["epoch2_s"])  # the dry run's epoch 2 is its config's steady epoch
    assert math.isfinite(epoch["hours"]) and epoch["hours"] == pytest.approx(
        (epoch["first_epoch_s"] + epoch["steady_epoch_s"]) / 3600)
    assert epoch["gpu_peak_mb"] is None and epoch["runs_per_gpu"] is None  # no CUDA: nothing logged
    for name, precision in (("bench_fp32", "32-true"), ("bench_bf16", "bf16-mixed")):
        result = json.loads((dry_run / f"{name}.json").read_text())["jedi"]
        assert result["precision"] == precision and result["wm_update_s"] > 0
        assert summary[name]["jedi"] == result


@pytest.mark.skipif(torch.cuda.is_available(), reason="this machine has CUDA")
def test_without_cuda_the_check_stops_in_one_line_with_status_2(tmp_path):
    done = gpu_check(tmp_path / "out", JEDI_GPU_CHECK_CPU="0")
    assert done.returncode == 2 and done.stdout == ""
    assert done.stderr.startswith("gpu_check: error: no CUDA device visible") and done.stderr.count("\n") == 1
    assert not (tmp_path / "out").exists()


def test_runs_per_gpu_are_the_gpu_over_the_peak_with_headroom_and_context(tmp_path):
    from tools.gpu.summary import memory

    (tmp_path / "csv").mkdir()
    (tmp_path / "csv" / "metrics.csv").write_text("epoch,step,memory/gpu_peak_mb,time/epoch_s\n0,9,9000.0,\n"
                                                  "0,10,,3.0\n1,20,10000.0,2.0\n")
    got = memory(tmp_path, gpu_gb=80, headroom=0.2, context_mb=1024)
    assert got["gpu_peak_mb"] == 10000.0 and got["per_run_mb"] == pytest.approx(13024.0)
    assert got["runs_per_gpu"] == 5  # 80e9 B = 76,294 MiB over 13,024 MiB per run
