"""What a config's run costs on this CPU: per phase, FLOPs per update, updates/s and the achieved GFLOP/s beside the
core's matmul rate; for the whole run, its updates, FLOPs, FLOPs per env step and the updates' estimated time.

    python -m tools.bench.config_cost configs/atari_cpu.yaml --game KungFuMaster   # one thread, that game's actions
    python -m tools.bench.config_cost configs/atari_cpu.yaml configs/catch.yaml --json
    python -m tools.bench.config_cost configs/atari_cpu.yaml --variant "d64=--model.dynamics.init_args.channels [64]"

Each positional config is one variant; `--variant LABEL=ARGS` adds the first config with `jedi fit` arguments
ARGS on top (parsed by `jedi fit`'s own parser), so design choices are compared side by side in one process. The
run's env steps and epochs are the config's (`collector`, `trainer.max_epochs`). An update is timed as `jedi fit`'s
CPU start line times it (`jedi.training.estimate.timed_updates`: loss, backward, clip, optimizer step on copies of
the networks, random segments of the phase's shapes), as the median of `--repeats` after one warm-up. The matmul
rate is a float32 512x512 matmul on the same threads.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import shlex
import statistics
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import torch

from jedi.run.configs import ConfigNotFoundError, resolve_config
from jedi.training.estimate import PHASE_LABELS, timed_updates, update_flops

MATMUL = 512


def matmul_rate(size: int = MATMUL, repeats: int = 20) -> float:
    """FLOP/s of a float32 size x size matmul on torch's current threads (the median of `repeats`)."""
    a, b = torch.randn(size, size), torch.randn(size, size)
    a @ b
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        a @ b
        times.append(time.perf_counter() - start)
    return 2 * size**3 / statistics.median(times)


def build(args: list[str]) -> Any:
    """`jedi fit ARGS`'s model, datamodule, trainer and collector, built by its own CLI without running it."""
    from jedi.cli.fit import make_cli
    from jedi.training.collector import EnvCollector

    with contextlib.redirect_stderr(io.StringIO()):
        cli = make_cli(args, run=False)
    collector = next(c for c in cli.trainer.callbacks if isinstance(c, EnvCollector))
    return cli.model, cli.datamodule, cli.trainer, collector


def env_steps_per_epoch(collector: Any, epochs: int) -> list[int]:
    """The env steps each epoch collects, 1-based order: the first epoch's random steps (at least its minimum), then
    `steps_per_epoch`, never past the budget."""
    steps, total = [], 0
    for epoch in range(1, epochs + 1):
        want = collector.first_epoch[0] if epoch == 1 else collector.steps_per_epoch
        take = max(min(want, collector.budget - total), 0)
        steps.append(take)
        total += take
    return steps


def measure(label: str, args: list[str], repeats: int) -> dict[str, Any]:
    """One variant: per phase FLOPs and seconds per update, the run's updates and totals."""
    agent, datamodule, trainer, collector = build(args)
    phases, frame_shape, epochs = datamodule.phases, datamodule.frame_shape, trainer.max_epochs
    flops = update_flops(agent, phases, frame_shape)
    seconds = timed_updates(agent, phases, frame_shape, repeats=repeats)
    env_steps = env_steps_per_epoch(collector, epochs)
    out: dict[str, Any] = {"label": label, "args": args, "game": datamodule.game, "epochs": epochs,
                           "env_steps": sum(env_steps), "random_env_steps": env_steps[0], "phases": {}}
    for name, phase in phases.items():
        updates = sum(phase.steps_in_epoch(e) for e in range(1, epochs + 1))
        out["phases"][name] = {"batch_size": phase.batch_size, "segment_length": phase.segment_length,
                               "gflop_per_update": flops[name] / 1e9, "s_per_update": seconds[name],
                               "updates_per_s": 1 / seconds[name], "gflop_per_s": flops[name] / seconds[name] / 1e9,
                               "updates": updates, "run_tflop": flops[name] * updates / 1e12,
                               "run_s": seconds[name] * updates}
    total_flops = sum(p["run_tflop"] for p in out["phases"].values()) * 1e12
    out |= {"run_tflop": total_flops / 1e12, "gflop_per_env_step": total_flops / max(out["env_steps"], 1) / 1e9,
            "updates_s": sum(p["run_s"] for p in out["phases"].values())}
    return out


def table(results: list[dict[str, Any]], matmul: float, threads: int) -> str:
    """The variants' phases and totals as Markdown tables."""
    lines = [f"matmul {MATMUL}x{MATMUL} float32 on {threads} thread{'s' if threads > 1 else ''}: {matmul / 1e9:.1f} GFLOP/s", "",
             "| variant | phase | batch x segment | GFLOP / update | updates / s | GFLOP/s (of matmul) | updates in run | "
             "run TFLOP | run time |", "|---|---|---|---|---|---|---|---|---|"]
    for r in results:
        for name, p in r["phases"].items():
            lines.append(f"| {r['label']} | {PHASE_LABELS[name]} | {p['batch_size']} x {p['segment_length']} "
                         f"| {p['gflop_per_update']:.2f} | {p['updates_per_s']:.2f} "
                         f"| {p['gflop_per_s']:.1f} ({p['gflop_per_s'] * 1e9 / matmul:.0%}) | {p['updates']:,} "
                         f"| {p['run_tflop']:.1f} | {p['run_s'] / 60:.0f} min |")
    lines += ["", "| variant | game | epochs | env steps (random) | run TFLOP | GFLOP / env step | updates' time |",
              "|---|---|---|---|---|---|---|"]
    for r in results:
        lines.append(f"| {r['label']} | {r['game']} | {r['epochs']} | {r['env_steps']:,} ({r['random_env_steps']:,}) "
                     f"| {r['run_tflop']:.1f} | {r['gflop_per_env_step']:.2f} | {r['updates_s'] / 60:.0f} min |")
    return "\n".join(lines)


def variants(configs: Sequence[Path], extra: Sequence[str], game: str | None) -> list[tuple[str, list[str]]]:
    """(label, `jedi fit` arguments) of each config and each `LABEL=ARGS` variant over the first config."""
    game_args = ["--data.game", game] if game else []
    out = [(str(c), ["--config", str(c), *game_args]) for c in configs]
    for spec in extra:
        label, sep, args = spec.partition("=")
        if not sep or not label:
            raise ValueError(f"--variant wants LABEL=ARGS, got {spec!r}")
        out.append((label, ["--config", str(configs[0]), *game_args, *shlex.split(args)]))
    return out


def main(argv: Sequence[str] | None = None) -> int:
    """Measure each variant and print the tables (or JSON)."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("configs", nargs="+", type=Path, help="config files, one variant each")
    p.add_argument("--variant", action="append", default=[], metavar="LABEL=ARGS",
                   help="the first config with these `jedi fit` arguments on top (repeatable)")
    p.add_argument("--game", help="the game (its action count sizes the networks; default: each config's)")
    p.add_argument("--threads", type=int, default=1, help="torch threads (default 1: one core)")
    p.add_argument("--repeats", type=int, default=3, help="timed updates per phase after one warm-up")
    p.add_argument("--json", action="store_true", help="print one JSON object instead of the tables")
    a = p.parse_args(argv)
    try:  # a file, or a shipped config's name (`jedi fit --config` reads either)
        for c in a.configs:
            resolve_config(str(c))
    except ConfigNotFoundError as err:
        print(f"config_cost: error: {err}", file=sys.stderr)
        return 2
    if a.threads < 1 or a.repeats < 1:
        print("config_cost: error: --threads and --repeats must be >= 1", file=sys.stderr)
        return 2
    torch.set_num_threads(a.threads)
    try:
        specs = variants(a.configs, a.variant, a.game)
    except ValueError as err:
        print(f"config_cost: error: {err}", file=sys.stderr)
        return 2
    results = [measure(label, args, a.repeats) for label, args in specs]
    matmul = matmul_rate()
    if a.json:
        print(json.dumps({"threads": a.threads, "matmul_gflop_per_s": matmul / 1e9, "variants": results}, indent=1))
    else:
        print(table(results, matmul, a.threads))
    return 0


if __name__ == "__main__":
    sys.exit(main())
