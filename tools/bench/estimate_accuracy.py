"""How close a CPU run's start-line estimate came: per phase, the estimated seconds of its updates against the sum of
the `time/<phase>_s` its epochs logged.

    python -m tools.bench.estimate_accuracy runs/KungFuMaster-seed1            # one run (each of its starts)
    python -m tools.bench.estimate_accuracy runs/a runs/b --json

`jedi fit` on a CPU appends each start's estimate to the run directory's `cpu_estimate.jsonl` (epochs first..last,
seconds per phase); the measured seconds are the run's `csv/metrics.csv`, summed over the same epochs (the epochs a
start did not reach are left out of both sides: the estimate is its timed seconds per update times the updates of
the epochs reached).
"""

from __future__ import annotations

import argparse
import csv
import json
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from jedi.training.estimate import ESTIMATE_FILE, PHASE_LABELS

TOLERANCE = 0.25  # the estimate's bound: within +-25% of the measured time, per phase


def measured_seconds(run: Path) -> dict[int, dict[str, float]]:
    """Per 1-based epoch, the seconds of each phase's updates the run logged (`time/<phase>_s`)."""
    out: dict[int, dict[str, float]] = {}
    with (run / "csv" / "metrics.csv").open() as f:
        for row in csv.DictReader(f):
            if not row.get("epoch"):
                continue
            for phase in PHASE_LABELS:
                value = row.get(f"time/{phase}_s")
                if value:
                    out.setdefault(int(float(row["epoch"])) + 1, {})[phase] = float(value)
    return out


def compare(run: Path) -> list[dict[str, Any]]:
    """One row per start and phase: estimated and measured seconds over the epochs the start reached, their ratio."""
    measured = measured_seconds(run)
    rows = []
    for line in (run / ESTIMATE_FILE).read_text().splitlines():
        est = json.loads(line)
        reached = [e for e in range(est["first_epoch"], est["last_epoch"] + 1) if e in measured]
        if not reached:
            continue
        for phase, per_update in est["per_update_s"].items():
            updates = est["updates"][phase]  # per epoch, first_epoch..last_epoch
            estimated = per_update * sum(updates[e - est["first_epoch"]] for e in reached)
            seen = sum(measured[e].get(phase, 0.0) for e in reached)
            if not any(updates[e - est["first_epoch"]] for e in reached):
                continue  # a phase that made no update in these epochs
            rows.append({"run": str(run), "epochs": f"{reached[0]}-{reached[-1]}", "phase": phase,
                         "estimated_s": estimated, "measured_s": seen,
                         "ratio": estimated / seen if seen else float("nan")})
    return rows


def table(rows: list[dict[str, Any]]) -> str:
    """The rows as a Markdown table."""
    lines = ["| run | epochs | phase | estimated | measured | estimated / measured | within 25% |",
             "|---|---|---|---|---|---|---|"]
    for r in rows:
        ok = "yes" if abs(r["ratio"] - 1) <= TOLERANCE else "no"
        lines.append(f"| {r['run']} | {r['epochs']} | {PHASE_LABELS[r['phase']]} | {r['estimated_s']:.1f} s "
                     f"| {r['measured_s']:.1f} s | {r['ratio']:.2f} | {ok} |")
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    """Print the comparison of each run's estimates with its measured times."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("runs", nargs="+", type=Path, help="run directories of CPU runs")
    p.add_argument("--json", action="store_true", help="print one JSON object instead of the table")
    a = p.parse_args(argv)
    for run in a.runs:
        for needed in (run / ESTIMATE_FILE, run / "csv" / "metrics.csv"):
            if not needed.is_file():
                print(f"estimate_accuracy: error: {needed} not found (a CPU run of `jedi fit` writes it)", file=sys.stderr)
                return 2
    rows = [row for run in a.runs for row in compare(run)]
    print(json.dumps({"rows": rows}, indent=1) if a.json else table(rows))
    return 0


if __name__ == "__main__":
    sys.exit(main())
