"""What the analysis tools of one trained run share: its directory and checkpoint arguments, and the agent and the
replay (as it stood at that checkpoint) they name."""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from jedi.agent.agent import Agent
from jedi.cli.dream import action_meanings
from jedi.cli.fit import set_cpu_threads
from jedi.datamodules.replay import EpisodeReplay, replay_at_checkpoint
from jedi.run.checkpoints import CheckpointError, checkpoint_path, load_checkpoint_file

LOAD_ERRORS = (CheckpointError, ValueError, FileNotFoundError)  # reported by the tools as one line


def add_run_arguments(parser: argparse.ArgumentParser) -> None:
    """RUN, --ckpt and --json."""
    parser.add_argument("run", type=Path, help="a run directory (checkpoints/, replay/)")
    parser.add_argument("--ckpt", default="last", help="a checkpoint in RUN/checkpoints by name, or a path (default last)")
    parser.add_argument("--json", action="store_true", help="print one JSON object")


def load_run(run: Path, ckpt: str) -> tuple[Agent, EpisodeReplay]:
    """The run's agent at the checkpoint (weights_only, on the CPU, in eval mode) and its replay as of then."""
    path = checkpoint_path(run, ckpt)
    replay = replay_at_checkpoint(run, load_checkpoint_file(path))
    return Agent.load_from_checkpoint(path, map_location="cpu", weights_only=True).eval(), replay


def measure_and_print(name: str, args: argparse.Namespace, measure: Callable[[Agent, EpisodeReplay], dict[str, Any]],
                      table: Callable[[dict[str, Any], Sequence[str]], str]) -> int:
    """Load the run of `args` (add_run_arguments), measure it, print the table with the game's action names (or
    JSON with --json): 0; a missing or unreadable checkpoint or replay: one line `<name>: error: ...` on stderr, 2."""
    set_cpu_threads()
    try:
        result = measure(*load_run(args.run, args.ckpt))
    except LOAD_ERRORS as err:
        print(f"{name}: error: {err}", file=sys.stderr)
        return 2
    print(json.dumps(result, indent=1) if args.json else table(result, action_meanings(args.run)))
    return 0
