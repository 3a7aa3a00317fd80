"""Load test of `jedi ablate`: more cells than slots, one cell's fit killed mid-run, every cell finished exactly once.

    python -m tools.faults.ablate_load --launcher local              # 12 tiny Atari cells, --max-parallel 2
    python -m tools.faults.ablate_load --launcher ray --json ray.json

The grid is 6 games (3 Agent-Optimal, 3 Human-Optimal) x `--seeds` seeds of tests/training/tiny_atari.yaml (2
epochs, 120 env steps, a 1-episode final evaluation). Once a cell has written its first `last.ckpt`, its
`jedi fit` (local) or the Ray worker running it (ray) is SIGKILLed. Ray retries the lost task from the cell's
checkpoint; the local launcher marks the cell failed, and the same `jedi ablate` command run again resumes it and
skips the finished cells. Checked: every cell wrote scores.json; each cell's fit.log holds one fresh start, the
killed cell's also one resume (nothing ran twice); the last sweep's summary has no failed cell; its report
(`report.json`) scores every cell's run. Prints the figures (and `--json` writes them); exit status 1 when a check fails.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
TINY = ROOT / "tests" / "training" / "tiny_atari.yaml"  # 2 epochs, 120 env steps, a 1-episode final evaluation
GAMES = ("Breakout", "Krull", "Assault", "Qbert", "Frostbite", "Seaquest")  # 3 Agent-Optimal, 3 Human-Optimal games


def ablate_command(out: Path, seeds: int, launcher: str) -> list[str]:
    """The grid's `jedi ablate` command."""
    slots = ["--max-parallel", "2"] if launcher == "local" else ["--cpus-per-cell", "1", "--max-retries", "2"]
    return [sys.executable, "-m", "jedi", "ablate", "--variants", "jedi", "--games", ",".join(GAMES),
            "--seeds", f"1-{seeds}", "--base", str(TINY), "--out", str(out), "--launcher", launcher, *slots]


def fit_pids(path: Path) -> list[int]:
    """Pids of the `jedi fit` processes whose command line names `path` or a path under it (Linux: /proc)."""
    pids = []
    for proc in Path("/proc").glob("[0-9]*"):
        try:
            args = (proc / "cmdline").read_bytes().decode(errors="replace").split("\0")
        except OSError:
            continue
        if "fit" in args and any(a == str(path) or a.startswith(f"{path}/") for a in args):
            pids.append(int(proc.name))
    return pids


def parent(pid: int) -> int:
    """The parent pid of `pid` (field 4 of /proc/PID/stat)."""
    return int(Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[1])


def kill_one_cell(runs: list[Path], launcher: str, sweep: subprocess.Popen) -> Path | None:
    """Wait for a cell with a last.ckpt and a running fit, then SIGKILL its fit (local) or its Ray worker (ray)."""
    while sweep.poll() is None:
        for run in runs:
            pids = fit_pids(run)
            if (run / "checkpoints" / "last.ckpt").exists() and not (run / "scores.json").exists() and pids:
                os.kill(pids[0] if launcher == "local" else parent(pids[0]), signal.SIGKILL)
                return run
        time.sleep(0.1)
    return None


def headers(run: Path) -> list[str]:
    """The launcher's header lines in the cell's fit.log, one per start of its fit."""
    return [line for line in (run / "fit.log").read_text().splitlines() if line.startswith("== jedi ablate")]


def main(argv: list[str] | None = None) -> int:
    """Run the grid with one kill, rerun it if the launcher is local, check and print the figures."""
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--launcher", choices=("local", "ray"), default="local")
    p.add_argument("--seeds", type=int, default=2, help="seeds per game: 6 x N cells (default: %(default)s)")
    p.add_argument("--out", type=Path, default=Path("runs/ablate_load"), help="the grid (default: %(default)s)")
    p.add_argument("--json", type=Path, help="also write the figures here")
    args = p.parse_args(argv)
    out = args.out.resolve()
    runs = [out / "jedi" / f"{game}-seed{seed}" for game in GAMES for seed in range(1, args.seeds + 1)]
    command = ablate_command(out, args.seeds, args.launcher)
    env = {**os.environ, "RAY_USAGE_STATS_ENABLED": "0"}
    t0 = time.monotonic()
    sweep = subprocess.Popen(command, cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    killed = kill_one_cell(runs, args.launcher, sweep)
    last_out, _ = sweep.communicate()
    sweeps = [{"exit": sweep.returncode, "wall_s": round(time.monotonic() - t0, 1)}]
    if args.launcher == "local":
        t1 = time.monotonic()
        again = subprocess.run(command, cwd=ROOT, env=env, capture_output=True, text=True)
        sweeps.append({"exit": again.returncode, "wall_s": round(time.monotonic() - t1, 1)})
        last_out = again.stdout
    starts = {run.name: headers(run) for run in runs}
    summary = [line for line in last_out.splitlines() if line.startswith(f"jedi ablate: {len(runs)} cells:")]
    report = json.loads((out / "report.json").read_text()) if (out / "report.json").is_file() else {}
    figures = {
        "launcher": args.launcher, "cells": len(runs), "killed": killed.name if killed else None, "sweeps": sweeps,
        "finished": sum((run / "scores.json").is_file() for run in runs),
        "fresh_starts": sum("fresh start" in h for hs in starts.values() for h in hs),
        "resumes": {name: sum("resume" in h for h in hs) for name, hs in starts.items() if any("resume" in h for h in hs)},
        "summary": summary[-1] if summary else None,
        "report_runs": report.get("methods", {}).get("JEDI", {}).get("all", {}).get("n_runs"),
    }
    ok = (killed is not None and figures["finished"] == len(runs) and figures["fresh_starts"] == len(runs)
          and all(len(hs) == 1 + (name == killed.name) for name, hs in starts.items())
          and figures["resumes"] == {killed.name: 1} and figures["report_runs"] == len(runs)
          and "0 failed" in (figures["summary"] or ""))
    print(json.dumps(figures, indent=1))
    if not ok:
        print(last_out[-3000:], file=sys.stderr)
    if args.json:
        args.json.write_text(json.dumps(figures, indent=1) + "\n")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
