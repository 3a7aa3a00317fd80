"""Learning curves of runs from their CSV logs: a table (epoch, env steps, training return, time) and a PNG.

    python -m tools.analysis.learning_curve runs/catch-s1 runs/catch-s2 runs/catch-s3 [--every 10] [--png curves.png] [--json]
    python -m tools.analysis.learning_curve runs/catch-s1 --keys diagnostics/reward_accuracy_imagined,actor_critic/entropy

The training return is the mean return of the episodes that ended during each epoch's collection (with the collector's epsilon),
smoothed over `--smooth` epochs; the final evaluation (`scores.json`) is printed beside each run. `--keys` adds columns
of other logged metrics (docs/diagnostics.md), each the mean of the values logged during the epoch, not smoothed.
"""

from __future__ import annotations

import argparse
import csv
import json
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from jedi.run.scores import SCORES_FILE


def read_run(run: Path, keys: Sequence[str] = ()) -> dict[str, Any]:
    """Per-epoch env steps, training return, epoch time and the means of `keys` of a run, and its final evaluation."""
    epochs: dict[int, dict[str, list[float]]] = {}
    with (run / "csv" / "metrics.csv").open() as f:
        for row in csv.DictReader(f):
            if not row.get("epoch"):
                continue
            entry = epochs.setdefault(int(float(row["epoch"])), {})
            for k, v in row.items():
                if v and k != "epoch":
                    entry.setdefault(k, []).append(float(v))
    scores = run / SCORES_FILE
    final = json.loads(scores.read_text()) if scores.is_file() else None
    means = {e: {k: sum(v) / len(v) for k, v in m.items()} for e, m in epochs.items()}
    curve = [{"epoch": e + 1, "env_steps": m.get("env/steps"), "return": m.get("env/return"), "epoch_s": m.get("time/epoch_s")}
             | {k: m.get(k) for k in keys} for e, m in sorted(means.items()) if "env/steps" in m]
    return {"run": str(run), "curve": curve, "final_mean_return": final and final["mean_return"],
            "wall_s": sum(c["epoch_s"] or 0.0 for c in curve)}


def smooth(values: list[float | None], window: int) -> list[float | None]:
    """Trailing mean over `window` values, skipping missing ones."""
    out = []
    for i in range(len(values)):
        recent = [v for v in values[max(0, i - window + 1):i + 1] if v is not None]
        out.append(sum(recent) / len(recent) if recent else None)
    return out


def write_png(runs: list[dict[str, Any]], path: Path, window: int) -> None:
    """Training return (smoothed) against env steps, one line per run, final evaluations as dots."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(6, 4))
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    for r in runs:
        steps = [c["env_steps"] for c in r["curve"]]
        line, = ax.plot(steps, smooth([c["return"] for c in r["curve"]], window), label=Path(r["run"]).name)
        if r["final_mean_return"] is not None:
            ax.plot(steps[-1], r["final_mean_return"], "o", color=line.get_color())
    ax.set_xlabel("env steps")
    ax.set_ylabel(f"training return ({window}-epoch mean); dot: final 100-episode evaluation")
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=120)


def _number(value: float | None) -> str:
    """A table cell: two decimals, or '-' where the epoch logged no value."""
    return "-" if value is None else f"{value:.2f}"


def main() -> int:
    """Print the curves of the given runs; optionally write a PNG."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("runs", nargs="+", type=Path)
    p.add_argument("--every", type=int, default=10, help="print every N-th epoch")
    p.add_argument("--smooth", type=int, default=5, help="epochs in the trailing mean")
    p.add_argument("--png", type=Path)
    p.add_argument("--keys", type=lambda text: [k for k in text.split(",") if k], default=[],
                   help="comma-separated logged metrics to print beside the return (e.g. diagnostics/latent_error_step1)")
    p.add_argument("--json", action="store_true")
    a = p.parse_args()
    runs = [read_run(r, a.keys) for r in a.runs]
    if a.json:
        print(json.dumps(runs, indent=1))
    else:
        for r in runs:
            print(f"{r['run']}: final evaluation {r['final_mean_return']}, training wall time {r['wall_s'] / 60:.1f} min")
            returns = smooth([c["return"] for c in r["curve"]], a.smooth)
            print(f"  {'epoch':>5} {'env steps':>9} {'return':>7} {'s/epoch':>8}" + "".join(f" {k}" for k in a.keys))
            for c, ret in zip(r["curve"], returns, strict=True):
                if c["epoch"] % a.every == 0 or c["epoch"] == 1:
                    extra = "".join(f" {_number(c[k]):>{len(k)}}" for k in a.keys)
                    print(f"  {c['epoch']:>5} {c['env_steps']:>9.0f} {_number(ret):>7} {c['epoch_s'] or 0:>8.1f}{extra}")
    if a.png:
        write_png(runs, a.png, a.smooth)
    return 0


if __name__ == "__main__":
    sys.exit(main())
