"""The figures of `tools/gpu/check.sh` from its runs: the 1000-epoch projection, peak GPU memory, runs per GPU.

    python -m tools.gpu.summary --out DIR --full-config configs/jedi.yaml   # reads DIR/{debug,epoch}/, bench_*.json

From the steady-state epoch (the run in `DIR/epoch`, its second epoch): each phase's seconds per update
(`time/<phase>_s` over the epoch's updates) and the epoch's time outside updates (collection, diagnostics,
checkpoint) give an epoch of the full config's `steps_per_epoch`; its first epoch is its `first_epoch_steps` at
those rates plus `first_epoch_max_steps` random env steps at the first epoch's collection rate. Evaluations are
not included. Runs per GPU: `--gpu-gb` GB over (peak x (1 + `--headroom`) + `--context-mb`) per run.
Writes `DIR/summary.json` and prints it as lines.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import sys
from pathlib import Path
from typing import Any

import yaml

from jedi.datamodules.phases import PHASES
from jedi.training.progress import projected_epoch_s


def epochs(run: Path) -> dict[int, dict[str, float]]:
    """{epoch (1-based): {metric: value}} from the run's csv/metrics.csv, the rows of each epoch merged."""
    out: dict[int, dict[str, float]] = {}
    with (run / "csv" / "metrics.csv").open() as f:
        for row in csv.DictReader(f):
            values = {k: float(v) for k, v in row.items() if v and k not in ("epoch", "step")}
            out.setdefault(int(row["epoch"]) + 1, {}).update(values)
    return out


def losses_finite(run: Path) -> bool:
    """Whether every epoch logged each phase's loss, all of them finite."""
    logged = epochs(run)
    return bool(logged) and all(math.isfinite(m.get(f"{p}/loss", math.nan)) for m in logged.values() for p in PHASES)


def projection(run: Path, full: dict[str, Any]) -> dict[str, Any]:
    """The full config's first and steady epochs (seconds) and its whole run (hours), from the run's second epoch."""
    first, second = epochs(run)[1], epochs(run)[2]
    ran = yaml.safe_load((run / "config.yaml").read_text())["data"]["phases"]
    phases, collector = full["data"]["phases"], full["collector"]
    update_s = {p: second[f"time/{p}_s"] for p in PHASES}
    updates = {p: ran[p]["steps_per_epoch"] for p in PHASES}
    other_s = second["time/epoch_s"] - sum(update_s.values())  # collection, diagnostics, checkpoint
    steady = projected_epoch_s(update_s, updates, {p: phases[p]["steps_per_epoch"] for p in PHASES}, other_s)
    random_steps_s = collector["first_epoch_max_steps"] / first["env/steps_per_s"]
    first_epoch = projected_epoch_s(update_s, updates, {p: phases[p]["first_epoch_steps"] for p in PHASES},
                                    random_steps_s + second.get("time/diagnostics_s", 0.0))
    epochs_total = full["trainer"]["max_epochs"]
    return {"steady_epoch_s": steady, "first_epoch_s": first_epoch, "epochs": epochs_total,
            "seconds_per_update": {p: update_s[p] / updates[p] for p in PHASES}, "epoch2_s": second["time/epoch_s"],
            "hours": (first_epoch + (epochs_total - 1) * steady) / 3600}


def memory(run: Path, gpu_gb: float, headroom: float, context_mb: float) -> dict[str, Any]:
    """The run's peak GPU memory (MiB, `memory/gpu_peak_mb`; None without CUDA) and the runs one GPU holds."""
    peaks = [m["memory/gpu_peak_mb"] for m in epochs(run).values() if "memory/gpu_peak_mb" in m]
    if not peaks:
        return {"gpu_peak_mb": None, "per_run_mb": None, "runs_per_gpu": None}
    per_run = max(peaks) * (1 + headroom) + context_mb
    return {"gpu_peak_mb": max(peaks), "per_run_mb": per_run, "runs_per_gpu": int(gpu_gb * 1e9 / 2**20 // per_run),
            "gpu_gb": gpu_gb, "headroom": headroom, "context_mb": context_mb}


def bench(path: Path) -> dict[str, Any] | None:
    """tools/bench/train_steps.py's JSON, or None where that part did not write it."""
    return json.loads(path.read_text()) if path.is_file() else None


def main() -> int:
    """Write DIR/summary.json and print its figures."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", type=Path, required=True, help="gpu_check.sh's output directory")
    p.add_argument("--full-config", type=Path, required=True, help="the config whose whole run is projected")
    p.add_argument("--gpu-gb", type=float, default=80.0, help="GPU memory to share between runs, GB (default 80)")
    p.add_argument("--headroom", type=float, default=0.2, help="margin over each run's peak (default 0.2: 20%%)")
    p.add_argument("--context-mb", type=float, default=1024.0,
                   help="per-process CUDA context and library workspaces, MiB (default 1024)")
    a = p.parse_args()
    full = yaml.safe_load(a.full_config.read_text())
    summary: dict[str, Any] = {}
    if (a.out / "debug" / "csv" / "metrics.csv").is_file():
        summary["debug"] = {"epochs": len(epochs(a.out / "debug")), "losses_finite": losses_finite(a.out / "debug")}
    run = a.out / "epoch"
    if (run / "csv" / "metrics.csv").is_file() and 2 in epochs(run):
        summary["epoch"] = {"losses_finite": losses_finite(run), **projection(run, full),
                            **memory(run, a.gpu_gb, a.headroom, a.context_mb)}
    for precision in ("fp32", "bf16"):
        summary[f"bench_{precision}"] = bench(a.out / f"bench_{precision}.json")
    (a.out / "summary.json").write_text(json.dumps(summary, indent=2))
    for key, value in summary.get("epoch", {}).items():
        print(f"gpu_check: {key} = {value}")
    for precision in ("fp32", "bf16"):
        results = {k: v for k, v in (summary[f"bench_{precision}"] or {}).items() if k != "ratios"}
        for variant, result in results.items():
            steps = {k: round(v, 4) for k, v in result.items() if k.endswith("_s") and isinstance(v, float)}
            print(f"gpu_check: bench {precision} {variant}: {steps} peak_mem_mb={result.get('peak_mem_mb')}")
    return 0 if "epoch" in summary else 1


if __name__ == "__main__":
    sys.exit(main())
