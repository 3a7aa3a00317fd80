"""What tests share: the `jedi` command in a subprocess, the tiny configs, readers of a run's files, fillers."""

from __future__ import annotations

import csv
import json
import os
import subprocess
import sys
from pathlib import Path
from typing import NamedTuple

import numpy as np
import torch

from jedi.ablate.grid import expand_grid, parse_games, parse_seeds, parse_variants
from jedi.ablate.table import RUNNING
from jedi.datamodules.replay import EpisodeReplay

ROOT = Path(__file__).resolve().parents[1]
TESTS = ROOT / "tests"
DEBUG = ROOT / "configs" / "debug.yaml"  # every code path on real Breakout
TINY_CATCH = TESTS / "training" / "tiny_catch.yaml"  # every phase on Catch, a few seconds an epoch
# The shared tiny Catch run's flags (tests/conftest.py): evaluated every epoch (3 episodes) and at its end (2), with
# progress lines (off a terminal, one per update); TINY_CATCH_RUN adds a checkpoint every epoch.
TINY_CATCH_EVALUATED = ("--evaluation.every_n_epochs", "1", "--evaluation.episodes_during_training", "3",
                        "--evaluation.episodes", "2", "--trainer.enable_progress_bar", "true", "--progress.bar", "lines",
                        "--progress.every_s", "0")
TINY_CATCH_RUN = (*TINY_CATCH_EVALUATED, "--periodic_checkpoint.every_n_epochs", "1")
TINY_ATARI = TESTS / "training" / "tiny_atari.yaml"
SHARED_BASELINES = ROOT.parent / "shared" / "baselines"  # the paper's tables beside a development checkout
ABLATE_CONFIGS = TESTS / "ablate"  # jedi.yaml's stand-in variants for `jedi ablate` grids

# Fits compared bit for bit run on one thread: with two, CPU reductions may sum in another order from run to run
# (weights apart in their last bits), and such a test compares what a feature changes, not thread scheduling.
ONE_THREAD = {"OMP_NUM_THREADS": "1"}
HELP_LINE = "jedi fit --help lists every key"  # the second line of a command-line or config parse error, and the last
PARSE_ERRORS = {"did you mean 'Breakout'", "no_such_key"}  # the messages of tests/test_fit_command.py that are parse errors


class Done(NamedTuple):
    """What an in-process `jedi` command returned and printed."""

    returncode: int
    stdout: str
    stderr: str


def jedi(*args: str, check: bool = True, env: dict[str, str] | None = None, timeout: float = 600
         ) -> subprocess.CompletedProcess:
    """Run `python -m jedi ARGS` from the repository root (`env`: variables added to this process's)."""
    done = subprocess.run([sys.executable, "-m", "jedi", *args], cwd=ROOT, capture_output=True, text=True, timeout=timeout,
                          env=None if env is None else {**os.environ, **env})
    if check and done.returncode != 0:
        raise AssertionError(f"jedi {' '.join(args)} exited {done.returncode}:\n{done.stderr[-3000:]}")
    return done


def replay_steps(run: Path) -> int:
    """Steps in the replay as the run's last checkpoint records it."""
    checkpoint = torch.load(run / "checkpoints" / "last.ckpt", weights_only=True)
    return int(checkpoint["OnlineReplayDataModule"]["replay"]["n_steps"])


def final_state(run: Path) -> dict[str, torch.Tensor]:
    """The agent's weights in the run's last checkpoint."""
    return torch.load(run / "checkpoints" / "last.ckpt", weights_only=True)["state_dict"]


HOLD = ("import sys, time; from pathlib import Path; from jedi.run.lock import lock_run; "
        "h = lock_run(Path(sys.argv[1])); print('locked', flush=True); time.sleep(600)")


def hold_in_subprocess(run_dir: Path) -> subprocess.Popen:
    """A process that locks `run_dir` and sleeps; returns once it holds the lock."""
    process = subprocess.Popen([sys.executable, "-c", HOLD, str(run_dir)], stdout=subprocess.PIPE, text=True)
    assert process.stdout.readline().strip() == "locked"
    return process


def write_csv(path: Path, header: list[str], rows: list[list[object]]) -> Path:
    """A small CSV file for a test."""
    with path.open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(header)
        w.writerows(rows)
    return path


def frame(episode: int, t: int = 0) -> np.ndarray:
    """A 64x64x3 frame that says where it came from: channel 0 holds the episode + 1, channel 1 the time t."""
    f = np.zeros((64, 64, 3), dtype=np.uint8)
    f[..., 0], f[..., 1] = episode + 1, t
    return f


def fill(replay: EpisodeReplay, lengths: list[int], *, close_last: bool = True, base: int = 0) -> None:
    """Episodes of the given lengths, numbered from `base`; action t % 3, reward t at step t."""
    for e, length in enumerate(lengths, start=base):
        replay.start_episode(frame(e))
        for t in range(length):
            end = close_last or e < base + len(lengths) - 1
            replay.add_step(t % 3, float(t), end and t == length - 1, False, frame(e, t + 1))


# `jedi ablate` grids: jedi + the test variant (tests/ablate/variant_b.yaml) on Breakout, seed 1, debug-size fits.
FIT_ARGS = ["--", "--trainer.max_epochs", "1", "--evaluation.episodes", "1", "--evaluation.num_envs", "1"]
# Two epochs for the interrupted sweep: after the first last.ckpt a whole epoch is left, so Ctrl-C lands mid-run
# even on a fast machine (with one epoch, only a 1-episode evaluation was left and the sweep could finish first).
TWO_EPOCHS = ["--", "--trainer.max_epochs", "2", "--evaluation.episodes", "1", "--evaluation.num_envs", "1"]
METHODS = {"jedi": "JEDI", "variant_b": "JEDI-b"}


def ablate_argv(out: Path, *args: str, variants: str = "jedi,variant_b", fit_args: list[str] = FIT_ARGS) -> list[str]:
    """`python -m jedi ablate` over jedi + the test variant on Breakout, seed 1, with one-epoch fits."""
    return [sys.executable, "-m", "jedi", "ablate", "--variants", variants, "--games", "Breakout", "--seeds", "1",
            "--base", str(DEBUG), "--configs-dir", str(ABLATE_CONFIGS), "--out", str(out), *args, *fit_args]


def ablate(out: Path, *args: str, fit_args: list[str] = FIT_ARGS) -> subprocess.CompletedProcess:
    """Run the sweep to its end."""
    env = {**os.environ, "RAY_USAGE_STATS_ENABLED": "0"}
    return subprocess.run(ablate_argv(out, *args, fit_args=fit_args), cwd=ROOT, capture_output=True, text=True, timeout=900,
                          env=env)


def runs(out: Path) -> dict[str, Path]:
    """The grid's two run directories by variant."""
    return {variant: out / variant / "Breakout-seed1" for variant in METHODS}


def fit_headers(run: Path) -> list[str]:
    """The lines `jedi ablate` wrote into a cell's fit.log, one per start of its fit (fresh start or resume)."""
    return [line for line in (run / "fit.log").read_text().splitlines() if line.startswith("== jedi ablate")]


def assert_finished_with_their_methods(out: Path, epochs: int = 1) -> None:
    """Both cells wrote scores.json with their variant's method, after 200 env steps then 50 per further epoch."""
    steps = 200 + 50 * (epochs - 1)
    for variant, run in runs(out).items():
        scores = json.loads((run / "scores.json").read_text())
        assert (scores["method"], scores["game"], scores["seed"]) == (METHODS[variant], "Breakout", 1)
        assert scores["env_steps"] == steps and len(scores["episode_returns"]) == 1
        assert f"epoch {epochs}/{epochs} | env {steps}/400" in (run / "fit.log").read_text()


def cells(tmp_path: Path, variants: str = "jedi,variant_b", games_: str = "Breakout", seeds: str = "1") -> list:
    """The grid's cells under tmp_path/out, with the test configs."""
    return expand_grid(parse_variants(variants, ABLATE_CONFIGS), parse_games(games_), parse_seeds(seeds),
                       out=tmp_path / "out", base=DEBUG, configs_dir=ABLATE_CONFIGS)


def finish(cell, method: str = "JEDI", returns: tuple[float, ...] = (1.0,)) -> None:
    """Write the scores.json a finished fit leaves in a grid cell's run directory."""
    cell.run_dir.mkdir(parents=True, exist_ok=True)
    cell.scores.write_text(json.dumps({"method": method, "game": cell.game, "seed": cell.seed, "env_steps": 100,
                                       "episode_returns": list(returns), "episode_lengths": [10] * len(returns),
                                       "mean_return": sum(returns) / len(returns)}))


class Recorder:
    """A grid display that records the running cells at each refresh, and can raise KeyboardInterrupt at one."""

    def __init__(self, statuses, interrupt_at: int | None = None) -> None:
        self.statuses, self.interrupt_at, self.running = statuses, interrupt_at, []

    def refresh(self) -> None:
        """Count the running cells; interrupt at the chosen refresh."""
        self.running.append(sum(s.state == RUNNING for s in self.statuses.values()))
        if len(self.running) == self.interrupt_at:
            raise KeyboardInterrupt
