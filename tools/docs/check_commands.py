"""Every example command of README.md and docs/*.md, listed or run with the shipped configs at tiny sizes.

    python -m tools.docs.check_commands --list       # each command, where it is, and run or skipped (and why)
    python -m tools.docs.check_commands --run        # run them all, each in a fresh scratch directory
    python -m tools.docs.check_commands --run --match 'jedi dream' --keep runs/doc-commands   # some, keeping the scratch
    python -m tools.docs.check_commands --run --jobs 2 --json results.json   # 2 at a time (fits first), results as JSON

The commands are the lines of the docs' fenced ```bash blocks (continuation lines joined at `\\`, trailing
`# comments` stripped). Every one is either in SKIPS, with the reason it cannot run here (a GPU, a DIAMOND clone,
a Ray or Slurm cluster, a pygame window, an installation step), or run by the handler of its prefix (HANDLERS),
which makes it finish in seconds with a few explicit substitutions:

- each `jedi fit` of a shipped config gets a tiny override file (`--config`, placed right after the doc's own
  configs, so that the doc's later flags still win): tests/training/tiny_atari.yaml or tiny_catch.yaml without the
  game, the seed and the plugin (the doc's configs and flags choose them), with Catch's TINY_CATCH, and with the
  pixel plugin's sizes (PIXEL_SIZES) where the doc's configs select it; the shipped configs' other keys
  (periodic_checkpoint.every_n_epochs, the run directory) stay theirs;
- `--episodes N` / `--record N` of `jedi evaluate` become 1, `jedi dream` trains a small probe (DREAM_ARGS, given or not);
- a local `jedi ablate` grid of named games runs one seed (`--seeds 1`) with the same tiny sizes after `--`; a grid
  over a whole subset (`--games all|AO|HO`) is checked with `--dry-run`, which parses every variant's configs and
  the arguments after `--` as its fits would, and lists its cells;
- what a command reads is made first: a run directory it names by the documented `jedi fit` that writes it
  (RUN_SOURCES, tiny, made once and copied), the input files it names (FILE_FIXTURES);
- `python -m tools.<folder>.<script>` runs the checkout's tool (the checkout on PYTHONPATH), a `--ckpt` it names
  replaced by `last` (a tiny run has no `epoch0030`).

What a `jedi fit` or `jedi evaluate` command's configs and flags amount to (its game, seed, plugin, run directory,
periodic checkpoints) is jedi's own answer: the config its `--print_config` prints, parsed in this process
(`resolved`), so the run directory is `jedi fit`'s (`trainer.default_root_dir`, by default `runs/<game>-seed<seed>`).

Each command runs with the scratch directory as its working directory (so `configs/...` names the shipped configs
from outside a checkout, as the README says, and `runs/...` lands there), `OMP_NUM_THREADS=1` unless set. Printed
per command: the command as documented, as run, and its status; after it ran, the files it must have written
are checked (they exist and, for JSON and PNG, parse). Exit status 1 when a command that should run failed, or when
a documented command is neither run nor skipped.
"""

from __future__ import annotations

import argparse
import contextlib
import copy
import io
import json
import os
import re
import shlex
import shutil
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from functools import cache
from pathlib import Path
from typing import Any

import yaml

from jedi.run.configs import shipped_path
from jedi.run.scores import SCORES_FILE, scores_record

ROOT = Path(__file__).resolve().parents[2]
DOCS = ("README.md", "docs/*.md")
TIMEOUT_S = 1800  # a guard against a hung command, not a time limit on what runs

# documented command (regex, searched) -> why it is not run here. The first match wins.
SKIPS: list[tuple[str, str]] = [
    (r"^(python3[.\d]* -m venv|\. \S+/activate|pip install torch==|pip install \.$)",
     "installation into a fresh virtual environment (network): .ci/run does it"),
    (r"^git clone https://github.com/eloialonso/diamond", "fetches DIAMOND's code (network), for the commands with "
                                                          "--diamond-src (skipped)"),
    (r"^pip install torcheval", "installs DIAMOND's own dependencies (network), for the commands with --diamond-src "
                                "(skipped)"),
    (r"^pytest", "the test suite itself: CI runs it"),
    (r"^sudo ", "needs root and Debian's Slurm packages (slurmctld, slurmd, munge); tests/ablate/test_slurm.py "
                "starts that one-node Slurm where .ci/run installs them"),
    (r"^ray start", "starts a Ray cluster's head node"),
    (r"--address auto", "joins a running Ray cluster; tests/ablate/test_sweep.py runs the Ray launcher on a local "
                        "instance"),
    (r"--launcher slurm", "submits to a Slurm cluster (sbatch); tests/ablate/test_slurm.py runs the launcher on a "
                          "one-node Slurm where .ci/run installs it"),
    (r"--diamond-src", "needs a clone of eloialonso/diamond (DIR); tests/test_diamond_parity.py checks our side "
                       "against DIAMOND's recorded outputs"),
    (r"--interactive", "opens a pygame window; tests/dream/test_dream.py plays it headless"),
    (r"tools/gpu/check\.sh", "needs an NVIDIA GPU (CUDA)"),
    (r"^python -m tools\.analysis\.reference_policies\b",
     "100 + 100 test episodes and a 20-episode screen of every action per game (docs/atari_cpu.md); "
     "tests/test_clearly_learned.py runs it at 1 episode each"),
    (r"^python -m tools\.analysis\.mixed_policies\b",
     "100 test episodes of each policy (RoadRunner's left-running ones last thousands of steps); "
     "tests/test_mixed_policies.py runs it on Catch at 3 episodes"),
    (r"^python -m tools\.analysis\.dreamerv3_anchor\b",
     "reads danijar/dreamerv3's published score file (network); tests/test_dreamerv3_anchor.py runs it on a file "
     "of the same format"),
    (r"^python -m tools\.bench\.train_steps\b",
     "a benchmark at the paper's sizes (batch 32; torch.compile of every network), for timings only an idle "
     "machine gives (docs/benchmarks.md)"),
]

# A run directory a command names -> the documented `jedi fit` that writes it, made tiny (regex, fullmatch; \\N from
# the match). Catch runs are made for 10 epochs like every tiny Catch fit (TINY_CATCH: epoch0010.ckpt).
RUN_SOURCES: list[tuple[str, str]] = [
    (r"runs/Breakout-seed1", "--config configs/jedi.yaml"),  # README
    (r"runs/Catch-seed(\d+)", r"--config configs/catch.yaml --seed_everything \1"),  # docs/catch.md
    (r"runs/breakout-world-model/JEDI", "--config configs/breakout_world_model.yaml"),  # docs/dream.md
    (r"runs/breakout-world-model/PixelDiffusion",
     "--config configs/breakout_world_model.yaml --config configs/breakout_world_model_pixel.yaml"),
    (r"runs/wm-(\w+)", r"--config configs/atari_cpu.yaml --config configs/atari_cpu_world_model.yaml --data.game \1 "
                       r"--data.fixed_replay datasets/\1/train --trainer.default_root_dir runs/wm-\1"),  # atari_cpu.md
    (r"runs/pixel-(\w+)-seed(\d+)", r"--config configs/atari_cpu.yaml --config configs/ablations/pixel_diffusion.yaml "
                                    r"--data.game \1 --seed_everything \2 --trainer.default_root_dir runs/pixel-\1-seed\2"),
    (r"runs/(KungFuMaster|Boxing|RoadRunner)-seed(\d+)",  # docs/atari_cpu.md's development games
     r"--config configs/atari_cpu.yaml --data.game \1 --seed_everything \2"),
    (r"runs/(\w+)-seed(\d+)", r"--config configs/jedi.yaml --data.game \1 --seed_everything \2"),  # README, training.md
]
# `--runs runs/` of `jedi report` and `jedi ablate --report` read these runs (one Agent-Optimal and one
# Human-Optimal game, as the report needs): (run directory, where it goes under --runs / under --out).
REPORT_RUNS = [("runs/Breakout-seed1", "Breakout-seed1"), ("runs/MsPacman-seed3", "MsPacman-seed3")]

TINY_FILES = {"atari": ROOT / "tests" / "training" / "tiny_atari.yaml",
              "catch": ROOT / "tests" / "training" / "tiny_catch.yaml"}
# Catch for 10 epochs (configs/catch.yaml's periodic checkpoints: epoch0005, epoch0010) with a final evaluation
# (tiny_catch's 0 episodes write no scores.json).
TINY_CATCH = {"trainer": {"max_epochs": 10}, "evaluation": {"episodes": 2, "num_envs": 1}}
# The pixel plugin (configs/ablations/pixel_diffusion.yaml, breakout_world_model_pixel.yaml) at sizes that run in
# seconds: its UNet's middle attention and R's run at the lowest level, 8x8 after 4 levels, not at 64x64.
# Plugin-neutral: LatentDiffusion takes the same keys, so a grid of both plugins gets them too.
PIXEL_SIZES = {"dynamics": {"init_args": {"channels": [8, 8, 8, 8], "depths": [1, 1, 1, 1],
                                          "attention": [False, False, False, False], "cond_dim": 16}},
               "reward_end": {"depths": [1, 1, 1, 1]}}  # under `model`
DREAM_ARGS = {"--probe-steps": "20", "--probe-batch": "8", "--metric-contexts": "4"}  # defaults 1500, 64, 64
ONE = {"--episodes": "1", "--record": "1"}  # jedi evaluate: 1 test episode, 1 GIF
# jedi fit's own flags that outweigh the tiny file: test episodes (Boxing's last 1,780 steps) and updates per epoch
TINY_FIT = {"--evaluation.episodes": "1", "--evaluation.every_n_epochs": "0", "--data.phases.actor_critic.steps_per_epoch": "2"}


def input_file(name: str) -> Callable[[Path], None]:
    """A writer of the fixture `name` into a directory."""
    def make(directory: Path) -> None:
        FILE_FIXTURES[name](directory / name)
    make.fixture_name = name  # type: ignore[attr-defined]
    return make


def diamond_json(path: Path) -> None:
    """DIAMOND's published per-game scores, `{"Game": [score_seed1, ...]}`, from the shipped run-level HNS."""
    write_scores(path, "DIAMOND", as_json=True)


def runs_csv(path: Path) -> None:
    """A `method,game,seed,score` CSV of one method over the 26 games (STORM's shipped scores, renamed)."""
    write_scores(path, "STORM", as_json=False, rename="mine")


def write_scores(path: Path, method: str, as_json: bool, rename: str | None = None) -> None:
    """Raw scores of `method`'s runs (random + HNS x (human - random)) as DIAMOND's JSON or as a CSV."""
    import csv

    data = ROOT / "jedi" / "data"
    with (data / "atari100k_reference_scores.csv").open() as f:
        ref = {r["game"]: (float(r["random"]), float(r["human"])) for r in csv.DictReader(f)}
    with (data / "atari100k_run_hns.csv").open() as f:
        rows = [r for r in csv.DictReader(f) if r["method"] == method]
    scores = [(r["game"], int(r["seed"]), ref[r["game"]][0] + float(r["hns"]) * (ref[r["game"]][1] - ref[r["game"]][0]))
              for r in rows]
    path.parent.mkdir(parents=True, exist_ok=True)
    if as_json:
        games: dict[str, list[float]] = {}
        for game, _, score in sorted(scores, key=lambda s: (s[0], s[1])):
            games.setdefault(game, []).append(round(score, 3))
        path.write_text(json.dumps(games))
    else:
        lines = ["method,game,seed,score", *(f"{rename},{g},{s},{v:.3f}" for g, s, v in scores)]
        path.write_text("\n".join(lines) + "\n")


def diamond_agent(path: Path) -> None:
    """A DIAMOND agent saved by DIAMOND's code (tests/data/diamond_agent.pt; its sizes: tests/data/diamond_agent.yaml)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    shutil.copyfile(ROOT / "tests" / "data" / "diamond_agent.pt", path)


# A file a command reads and the docs leave to the reader -> how it is made (in the command's scratch directory).
def reference_file(path: Path) -> None:
    """A `reference_policies.py --out` file for the games of REPORT_RUNS (2 episodes of each reference, returns 0)."""
    from tools.analysis.reference_policies import summary

    games = [re.sub(r"-seed\d+$", "", dest) for _, dest in REPORT_RUNS]
    write_json(path, {g: {"random": summary(g, "random", [0.0, 0.0], 0),
                          "best_constant": summary(g, "constant NOOP", [0.0, 0.0], 0) | {"action": 0}} for g in games})


def write_json(path: Path, data: dict[str, Any]) -> None:
    """`data` as a JSON file."""
    path.write_text(json.dumps(data))


FILE_FIXTURES: dict[str, Callable[[Path], None]] = {
    "reference_policies.json": reference_file,
    "DIAMOND.json": diamond_json,
    "my_runs.csv": runs_csv,
    "path/to/agent_epoch_01000.pt": diamond_agent,
}
DIAMOND_SIZES = ROOT / "tests" / "data" / "diamond_agent.yaml"  # the config of that agent's sizes


@dataclass(frozen=True)
class DocCommand:
    """One command line of a fenced ```bash block: its text (joined, comment stripped) and where it is."""

    text: str
    source: str  # "docs/dream.md:8"


def extract(root: Path = ROOT) -> list[DocCommand]:
    """Every command of the fenced ```bash blocks of README.md and docs/*.md, in order."""
    paths = [p for pattern in DOCS for p in sorted(root.glob(pattern))]
    commands = []
    for path in paths:
        lines = path.read_text().splitlines()
        inside, pending, start = False, "", 0
        for number, line in enumerate(lines, 1):
            if line.startswith("```"):
                inside = line.strip() == "```bash" if not inside else False
                continue
            if not inside:
                continue
            text = re.sub(r"(^|\s)#.*$", "", line).strip()
            if not text and not pending:
                continue
            if not pending:
                start = number
            if text.endswith("\\"):
                pending += text[:-1].strip() + " "
                continue
            commands.append(DocCommand((pending + text).strip(), f"{path.relative_to(root)}:{start}"))
            pending = ""
    return commands


def skip_reason(text: str) -> str | None:
    """Why the documented command `text` is not run here, or None."""
    for pattern, reason in SKIPS:
        if re.search(pattern, text):
            return reason
    return None


@dataclass
class Fixture:
    """A run directory made first by a tiny `jedi fit` (cached by its arguments), copied to `dest`."""

    fit_args: tuple[str, ...]
    epochs: int | None  # --trainer.max_epochs appended, or the tiny override's
    run: str  # where that fit writes its run, relative to its working directory
    dest: str  # where the command finds it


@dataclass
class Plan:
    """How a documented command is run: the command line, what it needs first and the files it must write."""

    argv: list[str]
    fixtures: list[Fixture] = field(default_factory=list)
    files: list[Callable[[Path], None]] = field(default_factory=list)  # input files written into the scratch dir
    outputs: list[str] = field(default_factory=list)  # paths (relative to the scratch dir), checked after the run
    stdout: list[str] = field(default_factory=list)  # text its output must contain
    caches: tuple[tuple[str, ...], str] | None = None  # a fit whose run later fixtures may copy: (args, run)
    env: dict[str, str] = field(default_factory=dict)  # added to the command's environment

    def shown(self, tiny_dir: Path) -> str:
        """The command as run, `python -m jedi` written `jedi` and the tiny files' directory as TINY."""
        words = ["jedi" if a == "-m jedi" else a for a in self._joined()]
        return " ".join(shlex.quote(w).replace(str(tiny_dir), "TINY") for w in words)

    def needs(self) -> str:
        """What is made before the command runs, in words ("" for nothing)."""
        runs = [f"{f.dest} (tiny `jedi fit {' '.join(f.fit_args)}`{f' --trainer.max_epochs {f.epochs}' if f.epochs else ''})"
                for f in self.fixtures]
        files = [getattr(make, "fixture_name", "?") for make in self.files]
        return "; ".join(runs + files)

    def _joined(self) -> list[str]:
        argv = list(self.argv)
        if argv[:3] == [sys.executable, "-m", "jedi"]:
            return ["-m jedi", *argv[3:]]
        return ["python" if a == sys.executable else a for a in argv]


class Unhandled(Exception):
    """A documented command no handler runs and no skip rule covers."""


def options(args: list[str]) -> dict[str, list[str]]:
    """`--flag value` pairs (and `--flag=value`) of a command line, every value of a repeated flag."""
    out: dict[str, list[str]] = {}
    i = 0
    while i < len(args):
        a = args[i]
        if a == "--":
            break
        if a.startswith("--"):
            if "=" in a:
                k, v = a.split("=", 1)
                out.setdefault(k, []).append(v)
            elif i + 1 < len(args) and not args[i + 1].startswith("--"):
                out.setdefault(a, []).append(args[i + 1])
                i += 1
            else:
                out.setdefault(a, []).append("")
        i += 1
    return out


def replace_values(args: list[str], values: dict[str, str]) -> list[str]:
    """`args` with the value of each flag of `values` that it gives replaced."""
    out = list(args)
    for i, a in enumerate(out[:-1]):
        if a in values:
            out[i + 1] = values[a]
    return out


def shipped(value: str) -> Path | None:
    """The shipped config a `--config` value names (as `jedi fit` resolves it outside a checkout), or None."""
    return shipped_path(value)


# `resolved` swaps sys.stdout for the whole process while it parses: one parse at a time, Runner.report prints only
# between parses, and Runner.run_all resolves every command before its threads start.
RESOLVING = threading.Lock()


@cache
def resolved(args: tuple[str, ...], command: str = "fit") -> dict[str, Any]:
    """The config `jedi COMMAND ARGS` runs with, as its `--print_config` prints it: jedi's merging of the configs and
    flags, its run directory filled in. Parsed in this process, once per command line; nothing is built or created."""
    from jedi.cli.fit import make_cli
    from jedi.cli.parse_errors import ConfigError
    from jedi.run.configs import ConfigNotFoundError

    printed = io.StringIO()
    try:
        with RESOLVING, contextlib.redirect_stdout(printed), contextlib.suppress(SystemExit):  # --print_config exits
            make_cli([command, *args, "--print_config"])
    except (ConfigError, ConfigNotFoundError, ValueError) as e:
        raise Unhandled(f"jedi {command} {' '.join(args)}: {e}") from None
    return yaml.safe_load(printed.getvalue())


def run_dir(args: list[str], command: str = "fit") -> str:
    """Where `jedi COMMAND args` writes its run: jedi's `trainer.default_root_dir` (by default runs/<game>-seed<seed>)."""
    return resolved(tuple(args), command)["trainer"]["default_root_dir"]


def tiny_kind(args: list[str]) -> tuple[str, bool]:
    """The tiny file a fit of `args` takes (atari or catch) and whether its configs select the pixel plugin."""
    config = resolved(tuple(args))
    game, plugin = str(config["data"]["game"]), str(config["model"]["dynamics"]["class_path"])
    return ("catch" if game.lower() == "catch" else "atari"), "PixelDiffusion" in plugin


def tiny_values(kind: str, pixel: bool) -> dict[str, Any]:
    """The tiny override: the tiny file without its game, seed and plugin, Catch's with TINY_CATCH and, for the pixel
    plugin, with PIXEL_SIZES."""
    values = yaml.safe_load(TINY_FILES[kind].read_text())
    del values["seed_everything"], values["data"]["game"], values["model"]["dynamics"]["class_path"]
    if kind == "catch":
        for section, keys in TINY_CATCH.items():
            values[section] |= keys
    if pixel:
        for section, keys in copy.deepcopy(PIXEL_SIZES).items():
            values["model"][section] |= keys
    return values


def tiny_file(tiny_dir: Path, kind: str, pixel: bool) -> Path:
    """The tiny override as a config file in `tiny_dir` (written once)."""
    path = tiny_dir / f"tiny_{kind}{'_pixel' if pixel else ''}.yaml"
    if not path.is_file():
        tiny_dir.mkdir(parents=True, exist_ok=True)
        path.write_text(yaml.safe_dump(tiny_values(kind, pixel), sort_keys=False))
    return path


def flat_flags(values: dict[str, Any], prefix: str = "") -> list[str]:
    """A config as `--a.b value` flags (lists and booleans as YAML/JSON)."""
    flags = []
    for k, v in values.items():
        if isinstance(v, dict):
            flags += flat_flags(v, f"{prefix}{k}.")
        else:
            flags += [f"--{prefix}{k}", json.dumps(v) if not isinstance(v, str) else v]
    return flags


def with_tiny(args: list[str], tiny_dir: Path) -> list[str]:
    """`args` with `--config TINY` right after its last `--config` of a shipped config (so later flags still win)."""
    at = 0
    for i, a in enumerate(args[:-1]):
        if a == "--config" and shipped(args[i + 1]) is not None:
            at = i + 2
    if at == 0:
        return list(args)
    tiny = tiny_file(tiny_dir, *tiny_kind(args))
    fixed = ["--collector.budget", "0"] if "--data.fixed_replay" in args else []  # the tiny file's budget is not 0
    return [*args[:at], "--config", str(tiny), *args[at:], *fixed]


JEDI = [sys.executable, "-m", "jedi"]
DATASET = re.compile(r"datasets/(\w+)")  # a recorded dataset a command reads: datasets/<Game>[/train|/heldout]
RECORD = "tools.analysis.record_dataset"
TINY_RECORD = {"--steps": "60", "--heldout-steps": "60"}  # its documented 20,000 + 14,000 steps
LAB = "tools.analysis.dynamics_lab"
TINY_LAB = {"--updates": "20", "--eval-every": "10", "--windows": "8"}  # its documented 1,500 updates, 512 windows


def datasets(args: Iterable[str]) -> list[Callable[[Path], None]]:
    """Writers of the recorded datasets the arguments name (datasets/<Game>/...), each a tiny one of that game."""
    games = dict.fromkeys(m.group(1) for a in args if (m := DATASET.match(a)))

    def writer(game: str) -> Callable[[Path], None]:
        def make(directory: Path) -> None:
            if not (directory / "datasets" / game).exists():
                from tools.analysis import record_dataset

                with contextlib.redirect_stdout(io.StringIO()):
                    record_dataset.main([game, str(directory / "datasets" / game), *flat_pairs(TINY_RECORD)])
        make.fixture_name = f"datasets/{game}"  # type: ignore[attr-defined]
        return make

    return [writer(game) for game in games]


def flat_pairs(values: dict[str, str]) -> list[str]:
    """{"--a": "1"} -> ["--a", "1"]."""
    return [w for pair in values.items() for w in pair]


def run_fixture(path: str, dest: str | None = None) -> Fixture:
    """The fixture of the run directory `path` (RUN_SOURCES), copied to `dest` (default: the same path)."""
    if path == "RUN":
        raise Unhandled("names the placeholder RUN: a command block should name a run directory a documented fit writes")
    for pattern, source in RUN_SOURCES:
        m = re.fullmatch(pattern, path.rstrip("/"))
        if m:
            args = tuple(shlex.split(m.expand(source)))
            return Fixture(args, None, path.rstrip("/"), dest or path.rstrip("/"))
    raise Unhandled(f"no documented fit writes the run directory {path} (RUN_SOURCES)")


def plan_fit(args: list[str], tiny_dir: Path) -> Plan:
    """`jedi fit`: the tiny override after the doc's configs; a resume gets its run first (one tiny epoch)."""
    args = replace_values(args, TINY_FIT)
    run = run_dir(args)
    ckpt = options(args).get("--ckpt_path")
    plan = Plan([*JEDI, "fit", *with_tiny(args, tiny_dir)], files=datasets(args),
                outputs=[f"{run}/config.yaml", f"{run}/checkpoints/last.ckpt", f"{run}/scores.json"])
    # the periodic checkpoints of the epochs the tiny fit trains, named by the 1-based epoch (README)
    every = resolved(tuple(args))["periodic_checkpoint"]["every_n_epochs"]
    epochs = tiny_values(*tiny_kind(args))["trainer"]["max_epochs"]
    plan.outputs += [f"{run}/checkpoints/epoch{k:04d}.ckpt" for k in range(every, epochs + 1, every)] if every > 0 else []
    if ckpt:
        fresh = [a for i, a in enumerate(args) if a != "--ckpt_path" and (i == 0 or args[i - 1] != "--ckpt_path")]
        plan.fixtures.append(Fixture(tuple(fresh), 1, run, run))  # a run stopped after its first epoch
    else:
        plan.caches = (tuple(args), run)
    return plan


def plan_evaluate(args: list[str], tiny_dir: Path) -> Plan:
    """`jedi evaluate`: one episode (and GIF); its run directory made first, or the DIAMOND agent it names."""
    opts = options(args)
    out = replace_values(args, ONE)
    plan = Plan([])
    config = opts.get("--config", [""])[0]
    ckpt = opts.get("--ckpt_path", ["last"])[0]
    if config.startswith("runs/") and config.endswith("/config.yaml"):
        run = config.removesuffix("/config.yaml")
        plan.fixtures.append(run_fixture(run))
    else:
        run = run_dir(args, "evaluate")
    if ckpt in FILE_FIXTURES:  # a DIAMOND agent: the recorded one, its sizes after the doc's configs
        plan.files.append(input_file(ckpt))
        last = max(i for i, a in enumerate(out) if a == "--config") + 2
        out = [*out[:last], "--config", str(DIAMOND_SIZES), *out[last:]]
    else:
        out = with_tiny(out, tiny_dir)
    name = Path(ckpt).stem if ckpt.endswith((".pt", ".ckpt")) else ckpt
    plan.argv = [*JEDI, "evaluate", *out]
    plan.outputs = [opts["--output"][0]] if "--output" in opts else [f"{run}/scores_{name}.json"]
    if "--record" in opts:
        plan.outputs.append(f"{run}/episodes/episode_000.gif")
    return plan


def plan_dream(args: list[str], tiny_dir: Path) -> Plan:
    """`jedi dream RUN`: RUN made first; a small probe decoder and few metric contexts."""
    run = args[0].rstrip("/")
    opts = options(args)
    extra = [w for k, v in DREAM_ARGS.items() if k not in opts for w in (k, v)]
    ckpt = opts.get("--ckpt", ["last"])[0]
    out = f"{run}/dream/dream_{ckpt}"
    return Plan([*JEDI, "dream", *replace_values(args, DREAM_ARGS), *extra], fixtures=[run_fixture(run)],
                outputs=[f"{out}.png", f"{out}.json", f"{out}.[mg][pi][4f]"])  # .mp4, or .gif


def plan_report(args: list[str], tiny_dir: Path) -> Plan:
    """`jedi report`: the input files it names are made, `--runs runs/` holds two tiny runs (AO and HO games)."""
    opts = options(args)
    plan = Plan([*JEDI, "report", *args])
    for name in opts.get("--scores", []):
        if name not in FILE_FIXTURES:
            raise Unhandled(f"jedi report --scores {name}: no fixture makes it (FILE_FIXTURES)")
        plan.files.append(input_file(name))
    for runs in opts.get("--runs", []):
        plan.fixtures += [run_fixture(src, f"{runs.rstrip('/')}/{dest}") for src, dest in REPORT_RUNS]
    plan.outputs += opts.get("--json", []) + opts.get("--markdown", [])
    plan.outputs += [f"{d.rstrip('/')}/*.png" for d in opts.get("--plots", [])]
    plan.stdout += [rename.split("=", 1)[1] for rename in opts.get("--rename", [])]
    return plan


GRID_GAMES = re.compile(r"^(all|AO|HO)$")


def plan_ablate(args: list[str], tiny_dir: Path) -> Plan:
    """`jedi ablate`: --dry-run as is; --report over two tiny runs; a grid of named games at one seed, tiny sizes
    after `--`; a grid over a whole subset with --dry-run."""
    opts = options(args)
    out = opts.get("--out", ["runs/ablate"])[0].rstrip("/")
    if "--dry-run" in opts:
        return Plan([*JEDI, "ablate", *args], stdout=["jedi fit"])
    if "--report" in opts:
        plan = Plan([*JEDI, "ablate", *args], outputs=[f"{out}/report.json", f"{out}/report.md"])
        plan.fixtures += [run_fixture(src, f"{out}/jedi/{dest}") for src, dest in REPORT_RUNS]
        return plan
    split = args.index("--") if "--" in args else len(args)
    if GRID_GAMES.match(opts.get("--games", [""])[0]):
        return Plan([*JEDI, "ablate", *args[:split], "--dry-run", *args[split:]], stdout=["jedi fit"])
    grid, extra = replace_values(args[:split], {"--seeds": "1"}), args[split + 1:]
    tiny = flat_flags(tiny_values("atari", pixel=True))  # every variant's cells: plugin-neutral sizes
    plan = Plan([*JEDI, "ablate", *grid, "--", *tiny, *extra])
    variants, games = opts["--variants"][0].split(","), opts["--games"][0].split(",")
    plan.outputs = [f"{out}/{v}/{g}-seed1/scores.json" for v in variants for g in games] + [f"{out}/report.json"]
    return plan


def plan_tool(args: list[str], tiny_dir: Path) -> Plan:
    """`python -m tools.<folder>.<script> ...`: the checkout's tool; the run directories it names made first."""
    module, rest = args[1], args[2:]
    if module == RECORD:  # it writes its dataset: a small one
        rest = replace_values(rest, TINY_RECORD)
    elif module == LAB:  # D's updates on the tiny run's latents: a few
        rest = replace_values(rest, TINY_LAB)
    rest = replace_values(rest, {"--ckpt": "last"})  # a tiny run's periodic checkpoints stop at its few epochs
    plan = Plan([sys.executable, "-m", module, *rest], env={"PYTHONPATH": str(ROOT)},
                files=[] if module == RECORD else datasets(rest))
    for a in rest:
        if a.rstrip("/") == "runs":  # every run below runs/: the two tiny runs `jedi report --runs runs/` reads
            plan.fixtures += [run_fixture(src, f"runs/{dest}") for src, dest in REPORT_RUNS]
        elif a.startswith("runs/") or a == "RUN":
            plan.fixtures.append(run_fixture(a))
    opts = options(rest)
    plan.files += [input_file(name) for name in opts.get("--references", []) if name in FILE_FIXTURES]
    plan.outputs += opts.get("--png", []) + opts.get("--output", [])
    return plan


HANDLERS: dict[str, Callable[[list[str], Path], Plan]] = {  # command prefix -> its plan (the order runs go in)
    "jedi fit": plan_fit,
    "jedi evaluate": plan_evaluate,
    "jedi dream": plan_dream,
    "python -m tools.": plan_tool,
    "jedi report": plan_report,
    "jedi ablate": plan_ablate,
}


ASSIGNMENT = re.compile(r"^([A-Z_][A-Z0-9_]*)=(\S*)\s+")  # a leading `OMP_NUM_THREADS=1 ` of a command


def environment(text: str) -> tuple[dict[str, str], str]:
    """The leading `NAME=VALUE` assignments of a command and the command after them."""
    env = {}
    while m := ASSIGNMENT.match(text):
        env[m.group(1)] = m.group(2)
        text = text[m.end():]
    return env, text


def handler(text: str) -> tuple[str, Callable[[list[str], Path], Plan]] | None:
    """The prefix and handler that runs `text` (after its leading assignments), or None."""
    command = environment(text)[1]
    for prefix, fn in HANDLERS.items():
        if command.startswith(prefix):
            return prefix, fn
    return None


def plan(text: str, tiny_dir: Path) -> Plan:
    """How the documented command `text` is run, its leading assignments in its environment (raises Unhandled)."""
    found = handler(text)
    if found is None:
        raise Unhandled(f"{text}: no handler (HANDLERS) and no skip rule (SKIPS)")
    prefix, fn = found
    env, command = environment(text)
    words = shlex.split(command)
    args = words[2:] if prefix.startswith("jedi ") else words[1:]
    p = fn(args, tiny_dir)
    p.env = p.env | env
    return p


def classify(text: str) -> str:
    """`run`, `skip: <reason>` or `unhandled: <why>` for the documented command `text`."""
    reason = skip_reason(text)
    if reason is not None:
        return f"skip: {reason}"
    if handler(text) is None:
        return "unhandled: no handler (HANDLERS) and no skip rule (SKIPS)"
    try:
        with tempfile.TemporaryDirectory() as tiny:
            plan(text, Path(tiny))
    except Unhandled as e:
        return f"unhandled: {e}"
    return "run"


def unique(commands: Iterable[DocCommand]) -> dict[str, list[str]]:
    """Each distinct command text with the places the docs give it, fits first (their runs serve later commands)."""
    seen: dict[str, list[str]] = {}
    for c in commands:
        seen.setdefault(c.text, []).append(c.source)
    order = list(HANDLERS)
    rank = {t: next((i for i, p in enumerate(order) if t.startswith(p)), len(order)) for t in seen}
    return dict(sorted(seen.items(), key=lambda kv: rank[kv[0]]))


def check_output(path: Path) -> str | None:
    """Why the output file `path` is not right (missing, empty, a JSON or PNG that does not parse), or None."""
    if not path.is_file() or path.stat().st_size == 0:
        return f"{path.name}: missing or empty"
    if path.suffix == ".json":
        try:
            data = json.loads(path.read_text())
        except ValueError as e:
            return f"{path.name}: not JSON ({e})"
        if path.name.startswith("scores"):
            keys = score_keys(fit=path.name == SCORES_FILE)
            if not keys <= data.keys() or not data["episode_returns"]:
                return f"{path.name}: keys {sorted(data)}, expected {sorted(keys)} and episodes"
        if path.name == "report.json" and not data.get("methods"):
            return f"{path.name}: no methods"
    if path.suffix == ".png" and not path.read_bytes().startswith(b"\x89PNG"):
        return f"{path.name}: not a PNG"
    return None


def score_keys(fit: bool) -> set[str]:
    """The keys of a score file as jedi writes it (`scores_record`): its episodes, the evaluation's time and, for a
    fit's scores.json, the training's."""
    times = {"evaluation_s": 0.0} | ({"train_s": 0.0} if fit else {})
    return set(scores_record("", "", 0, 0, [0.0], [0], times))


@dataclass
class Result:
    """What running one documented command gave."""

    text: str
    sources: list[str]
    as_run: str
    status: str  # ok | failed: ... | skipped: ...
    seconds: float = 0.0
    directory: str = ""

    @property
    def ok(self) -> bool:
        return self.status == "ok"


class Runner:
    """Runs documented commands, each in a fresh directory under `base`; tiny fits that make runs are shared."""

    def __init__(self, base: Path, echo: bool = True) -> None:
        self.base = Path(base).resolve()  # the tiny override files are named from commands run elsewhere
        self.tiny_dir = self.base / "tiny"
        self.cache: dict[tuple[tuple[str, ...], int | None], Path] = {}  # fit args, epochs -> its working dir
        self.locks: dict[tuple[tuple[str, ...], int | None], threading.Lock] = {}
        self.lock = threading.Lock()
        self.count = 0
        self.echo = echo
        self.env = os.environ | {"OMP_NUM_THREADS": os.environ.get("OMP_NUM_THREADS", "1"), "MPLBACKEND": "Agg"}

    def scratch(self, name: str) -> Path:
        with self.lock:
            self.count += 1
            count = self.count
        path = self.base / f"{count:02d}-{re.sub(r'[^A-Za-z0-9]+', '-', name)[:60].strip('-')}"
        path.mkdir(parents=True)
        return path

    def call(self, argv: list[str], cwd: Path, log: Path, env: dict[str, str] | None = None) -> subprocess.CompletedProcess:
        with log.open("a") as f:
            f.write(f"$ {shlex.join(argv)}\n")
            f.flush()
            try:
                return subprocess.run(argv, cwd=cwd, env=self.env | (env or {}), stdout=f, stderr=subprocess.STDOUT,
                                      timeout=TIMEOUT_S, check=False)
            except subprocess.TimeoutExpired:
                return subprocess.CompletedProcess(argv, -9)

    def fixture_dir(self, fixture: Fixture) -> Path:
        """The working directory of the tiny fit a fixture copies from (made now unless cached)."""
        key = (fixture.fit_args, fixture.epochs)
        with self.lock:
            lock = self.locks.setdefault(key, threading.Lock())
        with lock:  # one fit per key, however many commands wait for it
            return self._fixture_dir(fixture, key)

    def _fixture_dir(self, fixture: Fixture, key: tuple[tuple[str, ...], int | None]) -> Path:
        if key not in self.cache:
            cwd = self.scratch("fixture " + " ".join(fixture.fit_args))
            for make in datasets(fixture.fit_args):
                make(cwd)
            args = with_tiny(list(fixture.fit_args), self.tiny_dir)
            epochs = ["--trainer.max_epochs", str(fixture.epochs)] if fixture.epochs else []
            done = self.call([*JEDI, "fit", *args, *epochs], cwd, cwd / "output.log")
            if done.returncode != 0 or not (cwd / fixture.run / "checkpoints" / "last.ckpt").is_file():
                raise RuntimeError(f"fixture fit {' '.join(fixture.fit_args)} failed (exit {done.returncode}; "
                                   f"{cwd / 'output.log'})")
            self.cache[key] = cwd
        return self.cache[key]

    def run(self, text: str, sources: list[str] | None = None) -> Result:
        """Run the documented command `text` (or report why not) and check what it wrote."""
        sources = sources or []
        reason = skip_reason(text)
        if reason is not None:
            return self.report(Result(text, sources, "-", f"skipped: {reason}"))
        try:
            p = plan(text, self.tiny_dir)
        except Unhandled as e:
            return self.report(Result(text, sources, "-", f"failed: {e}"))
        cwd = self.scratch(text)
        shown = p.shown(self.tiny_dir) + (f"\n    needs: {p.needs()}" if p.needs() else "")
        result = Result(text, sources, shown, "ok", directory=str(cwd))
        start = time.perf_counter()
        try:
            for fixture in p.fixtures:
                src, dest = self.fixture_dir(fixture) / fixture.run, cwd / fixture.dest
                shutil.copytree(src, dest, ignore=shutil.ignore_patterns(".lock"))
            for make in p.files:
                make(cwd)
        except (RuntimeError, OSError) as e:
            result.status = f"failed: setup: {e}"
            return self.report(result)
        log = cwd / "output.log"
        done = self.call(p.argv, cwd, log, p.env)
        result.seconds = time.perf_counter() - start
        output = log.read_text(errors="replace")
        problems = [f"exit {done.returncode}"] if done.returncode != 0 else []
        for pattern in p.outputs:
            matches = sorted(cwd.glob(pattern)) if re.search(r"[*?[]", pattern) else [cwd / pattern]
            problems += [f"{pattern}: nothing written"] if not matches else []
            problems += [f"{Path(pattern).parent}/{why}" for m in matches if (why := check_output(m))]
        problems += [f"output lacks {s!r}" for s in p.stdout if s not in output]
        if problems:
            tail = "\n".join("      " + line for line in output.splitlines()[-15:])
            result.status = f"failed: {'; '.join(problems)} (log: {log})\n{tail}"
        elif p.caches is not None:
            self.cache.setdefault((p.caches[0], None), cwd)
        return self.report(result)

    def run_all(self, commands: dict[str, list[str]], jobs: int = 1) -> dict[str, Result]:
        """Run `commands` (text -> where documented), `jobs` at a time: the fits first, whose runs the others copy."""
        from concurrent.futures import ThreadPoolExecutor

        for text in commands:  # every config parse here, before the threads (see RESOLVING)
            with contextlib.suppress(Unhandled):
                for fixture in plan(text, self.tiny_dir).fixtures:
                    with_tiny(list(fixture.fit_args), self.tiny_dir)
        fits = {t: s for t, s in commands.items() if t.startswith("jedi fit")}
        results: dict[str, Result] = {}
        with ThreadPoolExecutor(max(jobs, 1)) as pool:
            for group in (fits, {t: s for t, s in commands.items() if t not in fits}):
                results |= dict(zip(group, pool.map(lambda kv: self.run(*kv), group.items()), strict=True))
        return {t: results[t] for t in commands}

    def report(self, result: Result) -> Result:
        if self.echo:
            where = ", ".join(result.sources)
            took = f" ({result.seconds:.0f} s)" if result.seconds else ""
            with RESOLVING:  # never into the stdout a parse has borrowed
                print(f"documented: {result.text}    [{where}]\n    as run: {result.as_run}\n    status: {result.status}"
                      f"{took}", flush=True)
        return result


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter)
    mode = p.add_mutually_exclusive_group(required=True)
    mode.add_argument("--list", action="store_true", help="list every command: where, run or skipped (why)")
    mode.add_argument("--run", action="store_true", help="run every command that can run here")
    p.add_argument("--match", default="", help="only the commands containing this text")
    p.add_argument("--keep", type=Path, help="the scratch directory (kept); default a temporary one, removed")
    p.add_argument("--jobs", type=int, default=1, help="commands run at once (default 1)")
    p.add_argument("--json", type=Path, help="also write the results as JSON here")
    args = p.parse_args(argv)
    commands = unique(c for c in extract() if args.match in c.text)
    if args.list:
        statuses = {text: classify(text) for text in commands}
        with tempfile.TemporaryDirectory() as directory:
            tiny = Path(directory)
            for text, sources in commands.items():
                status = statuses[text]
                if status == "run":
                    p = plan(text, tiny)
                    detail = f"as run: {p.shown(tiny)}" + (f"\n          needs: {p.needs()}" if p.needs() else "")
                else:
                    detail = status.split(": ", 1)[1]
                print(f"{status.split(':')[0]:9s} {text}    [{', '.join(sources)}]\n          {detail}")
        counts = {k: sum(s.split(":")[0] == k for s in statuses.values()) for k in ("run", "skip", "unhandled")}
        print(f"{len(commands)} commands: {counts['run']} run, {counts['skip']} skipped, {counts['unhandled']} unhandled")
        return 1 if counts["unhandled"] else 0
    base = args.keep or Path(tempfile.mkdtemp(prefix="doc-commands-"))
    base.mkdir(parents=True, exist_ok=True)
    try:
        runner = Runner(base)
        results = list(runner.run_all(commands, args.jobs).values())
    finally:
        if args.keep is None:
            shutil.rmtree(base, ignore_errors=True)
    failed = [r for r in results if r.status.startswith("failed")]
    print(f"{len(results)} commands: {sum(r.ok for r in results)} ok, {len(failed)} failed, "
          f"{sum(r.status.startswith('skipped') for r in results)} skipped")
    if args.json:
        args.json.write_text(json.dumps([r.__dict__ for r in results], indent=1))
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
