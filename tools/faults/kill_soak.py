"""Kill soak: a debug-size run SIGKILLed at seeded random times, inside a checkpoint write and inside a replay
append, each resumed with `--ckpt_path last` to its end and compared bit for bit with the uninterrupted run.

    python -m tools.faults.kill_soak                          # 20 kills of tests/training/tiny_catch.yaml, 2 epochs
    python -m tools.faults.kill_soak --kills 5 --json soak.json --out runs/kill_soak5
    python -m tools.faults.kill_soak --config tests/training/tiny_atari.yaml --kills 10 --out runs/kill_soak_atari
    python -m tools.faults.kill_soak --threads 2 --kills 5 --out runs/kill_soak_2threads

Every fit runs on one thread unless `--threads N` (then the table also gives each resumed run's largest weight
difference from the uninterrupted one: multi-thread CPU reductions need not sum in the same order). Kill i is, for i % 5:
0, inside checkpoint write number k (a half-written temporary file, `jedi.run.kill_points.KillInCheckpointWrite`); 1, inside
the replay append of env step k (the step's data written, its frame half written, `jedi.run.kill_points.KillInReplayAppend`);
else SIGKILL of the fit's process group at a random time of the reference run (for i % 5 == 2 anywhere, start-up
included; else after its start-up); k and the times are drawn from `--seed`. Every kill lands inside the run: a
timed kill that finds the run finished (exit 0, or its scores.json written) is redrawn before the time it finished,
at most MAX_DRAWS times in all, and a kill point that never fires fails its trial. Compared with the uninterrupted run:
the final checkpoint's weights, optimizer and scheduler states, loop counters, RNG states, collector, sampler and
imagination states; the replay's bytes up to its length; scores.json and evaluations.csv (wall-clock fields
aside). Prints a table and `--json` writes it; exit status 1 when a resume failed or a run differs.
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch

ROOT = Path(__file__).resolve().parents[2]
TINY = ROOT / "tests" / "training" / "tiny_catch.yaml"
# The tiny config with a final evaluation and one after each epoch, so scores.json and evaluations.csv have content.
EVALUATION = ["--evaluation.episodes", "2", "--evaluation.num_envs", "2", "--evaluation.every_n_epochs", "1",
              "--evaluation.episodes_during_training", "2"]
CHECKPOINT_KEYS = ("epoch", "global_step", "state_dict", "optimizer_states", "lr_schedulers", "loops", "rng",
                   "imagination", "OnlineReplayDataModule")
CLOCK_FIELDS = {"train_s", "evaluation_s", "time_s", "wall_s"}  # wall-clock values: never equal between two runs
POLL_S = 0.02
MAX_DRAWS = 5  # draws of a timed kill's time, each before the time the previous draw's run had finished by


@dataclass
class Kill:
    """One trial: where the run was killed, whether its resume finished, and whether it ended bit-identical."""

    point: str
    landed: str = ""
    draws: int = 1  # of the kill time (a timed kill that found the run finished is redrawn)
    resumed: bool = False
    bit_exact: bool = False
    differs: str = ""
    max_weight_diff: float = 0.0  # the largest |difference| of a weight from the uninterrupted run's


def fit_command(run: Path, config: Path, epochs: int, extra: list[str]) -> list[str]:
    """`python -m jedi fit` of the soak's run in `run`."""
    return [sys.executable, "-m", "jedi", "fit", "--config", str(config), "--trainer.max_epochs", str(epochs),
            "--trainer.default_root_dir", str(run), *EVALUATION, *extra]


def fit_env(threads: int = 1) -> dict[str, str]:
    """`threads` torch threads (default one), output unbuffered."""
    return {**os.environ, "OMP_NUM_THREADS": str(threads), "PYTHONUNBUFFERED": "1"}


def run_fit(command: list[str], log: Path, kill_after_s: float | None = None,
            watch: Path | None = None, threads: int = 1) -> tuple[int, float, float | None]:
    """Run the fit, its output appended to `log`; SIGKILL its process group after `kill_after_s` if still running.
    Returns (exit status, wall seconds, seconds until `watch` existed or None)."""
    t0, seen = time.monotonic(), None
    with log.open("a") as out:
        process = subprocess.Popen(command, cwd=ROOT, env=fit_env(threads), stdout=out, stderr=subprocess.STDOUT,
                                   stdin=subprocess.DEVNULL, start_new_session=True)
        while process.poll() is None:
            now = time.monotonic() - t0
            if watch is not None and seen is None and watch.exists():
                seen = now
            if kill_after_s is not None and now >= kill_after_s:
                os.killpg(process.pid, signal.SIGKILL)
                process.wait()
                break
            time.sleep(POLL_S)
    return process.returncode, time.monotonic() - t0, seen


def last_epoch(run: Path) -> int | None:
    """The 1-based epoch of the run's last.ckpt (None when there is none)."""
    path = run / "checkpoints" / "last.ckpt"
    return torch.load(path, weights_only=True)["epoch"] + 1 if path.is_file() else None


def landed(run: Path, epochs: int) -> str:
    """Where a kill landed, as the run's files tell: before the first checkpoint, in epoch N, or after the last."""
    epoch = last_epoch(run)
    if epoch is None:
        return "before the first checkpoint"
    return "after the last checkpoint" if epoch >= epochs else f"in epoch {epoch + 1}"


def without_clock(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """The rows without their wall-clock fields."""
    return [{k: v for k, v in row.items() if k not in CLOCK_FIELDS} for row in rows]


def replay_bytes(run: Path, checkpoint: dict[str, Any]) -> dict[str, np.ndarray]:
    """Every replay array up to the checkpoint's lengths."""
    from jedi.datamodules.replay import replay_at_checkpoint

    replay = replay_at_checkpoint(run, checkpoint)
    arrays = {"frames": replay.frames.read(slice(0, replay.n_frames)),
              "episode_starts": replay.starts.read(slice(0, replay.n_episodes))}
    return arrays | {name: array.read(slice(0, replay.n_steps)) for name, array in replay.steps.items()}


def final_state(run: Path) -> dict[str, Any]:
    """What must be identical between the uninterrupted run and a killed-and-resumed one."""
    checkpoint = torch.load(run / "checkpoints" / "last.ckpt", weights_only=True)
    state = {key: checkpoint.get(key) for key in CHECKPOINT_KEYS}
    state["collector"] = checkpoint["callbacks"]["EnvCollector"]
    state["replay"] = replay_bytes(run, checkpoint)
    state["scores.json"] = without_clock([json.loads((run / "scores.json").read_text())])
    with (run / "evaluations.csv").open() as f:
        state["evaluations.csv"] = without_clock(list(csv.DictReader(f)))
    return state


def equal(a: Any, b: Any) -> bool:
    """Exact equality of nested dicts, lists, tensors and arrays (NaN equal to NaN)."""
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(equal(a[k], b[k]) for k in a)
    if isinstance(a, (list, tuple)) and isinstance(b, (list, tuple)):
        return len(a) == len(b) and all(equal(x, y) for x, y in zip(a, b, strict=True))
    if isinstance(a, torch.Tensor) and isinstance(b, torch.Tensor):
        return a.dtype == b.dtype and a.shape == b.shape and torch.equal(a.nan_to_num(), b.nan_to_num()) \
            if a.is_floating_point() else a.dtype == b.dtype and torch.equal(a, b)
    if isinstance(a, np.ndarray) and isinstance(b, np.ndarray):
        return a.dtype == b.dtype and np.array_equal(a, b, equal_nan=a.dtype.kind == "f")
    return type(a) is type(b) and a == b


def differences(reference: dict[str, Any], state: dict[str, Any]) -> list[str]:
    """The parts of `state` that are not bit-identical to the reference's (a weight, the replay, ...)."""
    out = []
    for key, value in reference.items():
        if isinstance(value, dict) and key in ("state_dict", "replay", "loops", "collector"):
            out += [f"{key}.{k}" for k in value if not equal(value[k], state[key].get(k))]
        elif not equal(value, state[key]):
            out.append(key)
    return out


def max_weight_diff(reference: dict[str, Any], state: dict[str, Any]) -> float:
    """The largest absolute difference between a weight of the two final checkpoints."""
    return max((float((reference["state_dict"][k].double() - v.double()).abs().max()) for k, v in state["state_dict"].items()
                if v.is_floating_point() and v.numel()), default=0.0)


def earliest_kill_s(index: int, started_s: float) -> float:
    """The earliest time of trial `index`'s timed kill: 0.5 s (start-up included) for i % 5 == 2, else `started_s`."""
    return 0.5 if index % 5 == 2 else started_s


def kill_points(kills: int, seed: int, epochs: int, steps: int, wall_s: float,
                started_s: float) -> list[tuple[str, list[str], float | None]]:
    """(description, extra fit arguments, kill time) of each trial, drawn from `seed`: random times anywhere in
    the reference run's wall time for i % 5 == 2, after its start-up (`started_s`, its config.yaml written) else."""
    rng = np.random.default_rng(seed)
    points = []
    for i in range(kills):
        if i % 5 == 0:
            k = int(rng.integers(1, epochs + 1))
            plugin = [{"class_path": "jedi.run.kill_points.KillInCheckpointWrite", "init_args": {"at_save": k}}]
            points.append((f"inside checkpoint write {k}", ["--trainer.plugins", json.dumps(plugin)], None))
        elif i % 5 == 1:
            k = int(rng.integers(1, steps + 1))
            callback = [{"class_path": "jedi.run.kill_points.KillInReplayAppend", "init_args": {"at_step": k}}]
            points.append((f"inside replay append {k}", ["--trainer.callbacks", json.dumps(callback)], None))
        else:
            t = float(rng.uniform(earliest_kill_s(i, started_s), 0.97 * wall_s))
            points.append((f"at {t:.1f} s", [], t))
    return points


def killed_run(run: Path, command: list[str], log: Path, kill_after: float | None, earliest_s: float,
               rng: np.random.Generator, threads: int = 1) -> tuple[int, float | None, int]:
    """Run the fit in a fresh `run` and kill it; a timed kill that finds the run finished (exit 0 or scores.json
    written) is redrawn before the time it had finished by, up to MAX_DRAWS draws. Returns (exit status of the
    last run, its kill time, draws)."""
    draws = 1
    while True:
        shutil.rmtree(run, ignore_errors=True)
        rc, wall_s, scores_s = run_fit(command, log, kill_after, watch=run / "scores.json", threads=threads)
        finished = rc == 0 or (run / "scores.json").is_file()
        if not finished or kill_after is None or draws == MAX_DRAWS:
            return rc, kill_after, draws
        done_s = min(wall_s, scores_s or wall_s, kill_after)  # the run had finished by then
        kill_after = float(rng.uniform(min(earliest_s, 0.5 * done_s), 0.97 * done_s))
        with log.open("a") as f:
            f.write(f"kill_soak: the run finished before the kill; redrawn at {kill_after:.1f} s\n")
        draws += 1


def trial(out: Path, index: int, point: tuple[str, list[str], float | None], args: argparse.Namespace,
          reference: dict[str, Any], earliest_s: float = 0.5) -> Kill:
    """Run, kill (inside the run), resume, compare."""
    description, extra, kill_after = point
    run = out / f"kill{index:02d}"
    log = out / f"kill{index:02d}.log"
    rng = np.random.default_rng([args.seed, index])  # the redraws of a timed kill
    log.unlink(missing_ok=True)  # a soak run again over the same --out starts each trial afresh
    rc, kill_after, draws = killed_run(run, fit_command(run, args.config, args.epochs, extra), log, kill_after,
                                       earliest_s, rng, args.threads)
    kill = Kill(description if draws == 1 else f"at {kill_after:.1f} s (draw {draws})", draws=draws)
    if rc == 0 or (run / "scores.json").is_file():
        kill.landed, kill.differs = "finished before the kill", "the kill did not land inside the run"
        return kill
    if rc == -signal.SIGKILL:
        kill.landed = landed(run, args.epochs)
    else:
        kill.landed, kill.differs = f"exit {rc} before any kill", f"see {log}"
        return kill
    rc, _, _ = run_fit(fit_command(run, args.config, args.epochs, ["--ckpt_path", "last"]), log, threads=args.threads)
    kill.resumed = rc == 0
    if not kill.resumed:
        kill.differs = f"resume exit {rc}, see {log}"
        return kill
    state = final_state(run)
    diffs = differences(reference, state)
    kill.max_weight_diff = max_weight_diff(reference, state)
    kill.bit_exact, kill.differs = not diffs, ", ".join(diffs[:4]) + (" ..." if len(diffs) > 4 else "")
    return kill


def table(kills: list[Kill]) -> str:
    """The soak's rows as a readable table."""
    rows = [("#", "kill point", "landed", "resumed", "bit-exact", "max |weight diff|", "what differed")]
    rows += [(str(i), k.point, k.landed, "yes" if k.resumed else "NO", "yes" if k.bit_exact else "NO",
              f"{k.max_weight_diff:.1e}", k.differs) for i, k in enumerate(kills)]
    widths = [max(len(r[c]) for r in rows) for c in range(len(rows[0]))]
    return "\n".join("  ".join(cell.ljust(w) for cell, w in zip(r, widths, strict=True)).rstrip() for r in rows)


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    """The soak's options."""
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--kills", type=int, default=20, help="trials, one kill each (default: %(default)s)")
    p.add_argument("--seed", type=int, default=0, help="seed of the kill points (default: %(default)s)")
    p.add_argument("--config", type=Path, default=TINY, help="the run's config (default: the tiny Catch of the tests)")
    p.add_argument("--epochs", type=int, default=2, help="the run's epochs (default: %(default)s)")
    p.add_argument("--steps", type=int, default=120, help="env steps of the run (default: %(default)s)")
    p.add_argument("--threads", type=int, default=1,
                   help="torch threads of every fit (default: %(default)s; with more, a resume is compared, not bit-exact)")
    p.add_argument("--out", type=Path, default=Path("runs/kill_soak"), help="trial directories (default: %(default)s)")
    p.add_argument("--json", type=Path, help="also write the rows and counts here")
    return p.parse_args(argv)


def main(argv: list[str] | None = None) -> int:
    """Reference run, then each trial; the table; 0 when every run resumed bit-exact."""
    args = parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    t0 = time.monotonic()
    ref = args.out / "reference"
    shutil.rmtree(ref, ignore_errors=True)  # a soak run again over the same --out: a fresh reference (not refused)
    (args.out / "reference.log").unlink(missing_ok=True)
    rc, wall_s, started_s = run_fit(fit_command(ref, args.config, args.epochs, []), args.out / "reference.log",
                                    watch=ref / "config.yaml", threads=args.threads)
    if rc != 0:
        print(f"kill_soak: the reference run failed (exit {rc}), see {args.out / 'reference.log'}", file=sys.stderr)
        return 2
    reference = final_state(ref)
    print(f"reference run: {wall_s:.1f} s ({started_s:.1f} s start-up)", flush=True)
    kills = []
    for i, point in enumerate(kill_points(args.kills, args.seed, args.epochs, args.steps, wall_s, started_s or 0.5)):
        kills.append(trial(args.out, i, point, args, reference, earliest_kill_s(i, started_s or 0.5)))
        print(f"kill {i}: {kills[-1].point}, {kills[-1].landed}: resumed {kills[-1].resumed}, bit-exact {kills[-1].bit_exact}",
              flush=True)
    exact = sum(k.bit_exact for k in kills)
    print(table(kills))
    largest = max((k.max_weight_diff for k in kills), default=0.0)
    print(f"{exact}/{len(kills)} bit-exact, {sum(k.resumed for k in kills)}/{len(kills)} resumed, largest weight "
          f"difference {largest:.1e}, {args.threads} thread(s), {time.monotonic() - t0:.0f} s")
    if args.json:
        args.json.write_text(json.dumps({"kills": [asdict(k) for k in kills], "bit_exact": exact,
                                         "resumed": sum(k.resumed for k in kills), "threads": args.threads,
                                         "max_weight_diff": largest, "reference_s": round(wall_s, 1),
                                         "start_up_s": round(started_s or 0.0, 1)}, indent=1) + "\n")
    return 0 if exact == len(kills) else 1


if __name__ == "__main__":
    sys.exit(main())
