"""`jedi ablate`: expand the grid, run its unfinished cells with the chosen launcher, show the live table, report."""

from __future__ import annotations

import argparse
import shlex
import signal
import sys
from pathlib import Path
from typing import NoReturn

from rich.console import Console

from jedi.ablate.grid import (
    Cell,
    GridError,
    cell_command,
    check_extra,
    expand_grid,
    is_finished,
    parse_games,
    parse_seeds,
    parse_variants,
    resumes,
)
from jedi.ablate.local import RETRIES, run_local
from jedi.ablate.precheck import check_cell_configs
from jedi.ablate.ray_launcher import RayOptions, RayStartError, import_ray, run_ray
from jedi.ablate.share import gpu_share
from jedi.ablate.slurm_launcher import (
    EXECUTORS,
    SlurmOptions,
    import_submitit,
    parse_mem,
    parse_sbatch,
    parse_time,
    run_slurm,
)
from jedi.ablate.table import FAILED, PENDING, SKIPPED, GridDisplay, Status, counts, render
from jedi.games import UnknownGameError
from jedi.run.configs import ConfigNotFoundError, resolve_config, resolve_config_dir

EXIT_FAILED, EXIT_BAD_INPUT, EXIT_INTERRUPTED = 1, 2, 130
LAUNCHER_FLAGS = {"max_parallel": ("local",), "retries": ("local",), "address": ("ray",), "max_retries": ("ray",),
                  "cpus_per_cell": ("ray", "slurm"),
                  "partition": ("slurm",), "time": ("slurm",), "mem": ("slurm",), "sbatch": ("slurm",),
                  "max_requeues": ("slurm",), "slurm_executor": ("slurm",)}
GRID_ARGS = ("variants", "games", "seeds")
SUBMITIT_DIR = ".submitit"  # the Slurm jobs' files (scripts, pickles, logs) under --out


class Parser(argparse.ArgumentParser):
    """argparse whose errors are GridErrors (one line, exit status 2, from `main`)."""

    def error(self, message: str) -> NoReturn:
        """Raise instead of printing the usage and exiting."""
        raise GridError(message)


def build_parser() -> Parser:
    """The options of `jedi ablate`."""
    p = Parser(prog="jedi ablate", description="Run a grid of variants x games x seeds, each cell one `jedi fit`; "
               "finished cells are skipped, unfinished ones resumed from last.ckpt. Arguments after `--` go to every fit.")
    grid = p.add_argument_group("grid")
    grid.add_argument("--variants", help="comma-separated: jedi (the base config alone) or <variant> of --configs-dir")
    grid.add_argument("--games", help="comma-separated game names (Catch too), or the paper's subsets AO, HO, all")
    grid.add_argument("--seeds", help="1-5, 1,3,7 or 3")
    grid.add_argument("--base", type=Path, default=Path("configs/jedi.yaml"),
                      help="base config; a shipped config's name where no such file exists (default: %(default)s)")
    grid.add_argument("--configs-dir", type=Path, default=Path("configs/ablations"),
                      help="the variants' configs, <variant>.yaml; the shipped ones where no such directory exists "
                           "(default: %(default)s)")
    grid.add_argument("--out", type=Path, default=Path("runs/ablate"),
                      help="grid directory: <out>/<variant>/<Game>-seed<S>/ (default: %(default)s)")
    run = p.add_argument_group("run")
    run.add_argument("--dry-run", action="store_true", help="print the grid and each cell's command; start nothing")
    run.add_argument("--report", action="store_true", help="only write the report over existing results (no grid: all of --out)")
    run.add_argument("--launcher", choices=("local", "ray", "slurm"), default="local", help="(default: %(default)s)")
    run.add_argument("--max-parallel", type=int,
                     help="local: cells at once (default: --cells-per-gpu per visible GPU, or 1)")
    run.add_argument("--retries", type=int, help="local: restarts of a cell whose fit is killed by a signal (the OOM killer's "
                                                 "SIGKILL), resuming from last.ckpt where there is one; as Ray's --max-retries "
                                                 f"(default: {RETRIES})")
    share = p.add_argument_group("resources (every launcher; a fit runs on one device)")
    share.add_argument("--cells-per-gpu", type=int,
                       help="K cells share each GPU, each capped at 0.95/K of its memory (default: 1)")
    share.add_argument("--gpus-per-cell", type=float,
                       help="0 (no GPU), 1, or 1/K like 0.5: the same as --cells-per-gpu K (default: 1 where there are GPUs)")
    share.add_argument("--cpus-per-cell", type=float,
                       help="ray, slurm: CPUs (and torch threads) per cell (default: ray 1, slurm 2)")
    ray = p.add_argument_group("ray")
    ray.add_argument("--address", help="join the Ray cluster at this address (default: start a local Ray instance)")
    ray.add_argument("--max-retries", type=int, help="retries (from last.ckpt) of a cell whose worker is lost (default: 3)")
    slurm = p.add_argument_group("slurm (through submitit; one job array, K cells a job with --cells-per-gpu K)")
    slurm.add_argument("--partition", help="the jobs' partition (default: the cluster's default partition)")
    slurm.add_argument("--time", help="each job's time limit, minutes or a Slurm time like 12:00:00; a job that reaches "
                                      "it is requeued and resumes from last.ckpt (default: 24:00:00)")
    slurm.add_argument("--mem", help="memory per cell, like 16G (default: the partition's)")
    slurm.add_argument("--sbatch", action="append", metavar="OPTION",
                       help="an extra #SBATCH option, written --sbatch=--account=lab (the = keeps it one value); repeat for more")
    slurm.add_argument("--max-requeues", type=int, help="time-outs after which a job is requeued, at most (default: 3; "
                                                        "preempted jobs are requeued without limit)")
    slurm.add_argument("--slurm-executor", choices=EXECUTORS,
                       help="local: run the same jobs as processes on this machine, without Slurm (default: slurm)")
    return p


def split_extra(argv: list[str]) -> tuple[list[str], list[str]]:
    """`jedi ablate` options, and the `jedi fit` arguments after the first `--`."""
    if "--" not in argv:
        return argv, []
    i = argv.index("--")
    return argv[:i], argv[i + 1:]


def check_args(args: argparse.Namespace, extra: list[str]) -> None:
    """Refuse options that do not go together, missing grid options and bad numbers."""
    given = [name for name in GRID_ARGS if getattr(args, name) is not None]
    if args.report and given and len(given) < len(GRID_ARGS):
        raise GridError("--report: give all of --variants, --games, --seeds (that grid's results) or none (all of --out)")
    if not args.report and len(given) < len(GRID_ARGS):
        raise GridError("the following arguments are required: " + ", ".join(f"--{n}" for n in GRID_ARGS if n not in given))
    for name, launchers in LAUNCHER_FLAGS.items():
        if getattr(args, name) is not None and args.launcher not in launchers:
            raise GridError(f"--{name.replace('_', '-')} is a --launcher {' or '.join(launchers)} option")
    for name in ("max_parallel", "retries", "max_retries", "max_requeues", "gpus_per_cell", "cpus_per_cell"):
        value = getattr(args, name)
        if value is not None and (value < 0 or (value == 0 and name in ("max_parallel", "cpus_per_cell"))):
            minimum = {"max_parallel": ">= 1", "cpus_per_cell": "> 0"}.get(name, ">= 0")
            raise GridError(f"--{name.replace('_', '-')} {value}: must be {minimum}")
    if args.launcher == "slurm" and args.cpus_per_cell is not None and args.cpus_per_cell != int(args.cpus_per_cell):
        raise GridError(f"--cpus-per-cell {args.cpus_per_cell}: Slurm gives whole CPUs")
    gpu_share(args.gpus_per_cell, args.cells_per_gpu)
    check_extra(extra)


def resolve_configs(args: argparse.Namespace) -> None:
    """`--base` and `--configs-dir`: as given where they exist, else the shipped config and directory they name."""
    try:
        base = Path(resolve_config(str(args.base))) if not args.report else args.base
    except ConfigNotFoundError as e:
        raise GridError(f"--base {e}") from None
    if not args.report and not base.is_file():
        raise GridError(f"--base {args.base}: no such config file")
    try:
        args.base, args.configs_dir = base, resolve_config_dir(args.configs_dir)
    except ConfigNotFoundError as e:
        raise GridError(f"--configs-dir {e}") from None


def grid_cells(args: argparse.Namespace) -> list[Cell]:
    """The grid's cells, paths made absolute (a Ray worker does not share the driver's working directory)."""
    configs_dir = args.configs_dir.resolve()
    return expand_grid(parse_variants(args.variants, configs_dir), parse_games(args.games), parse_seeds(args.seeds),
                       out=args.out.resolve(), base=args.base.resolve(), configs_dir=configs_dir)


def print_dry_run(console: Console, statuses: dict[Cell, Status], extra: list[str]) -> None:
    """The grid's table, then each cell's `jedi fit` command (or why it is skipped)."""
    console.print(render(statuses))
    for cell in statuses:
        if is_finished(cell):
            print(f"# {cell.name}: skipped, {cell.scores} exists")
            continue
        print(f"# {cell.name}: {'resume from last.ckpt' if resumes(cell) else 'fresh start'}, log {cell.log}")
        print(shlex.join(cell_command(cell, extra)))


def slurm_options(args: argparse.Namespace) -> SlurmOptions:
    """The Slurm jobs' options from the command line, the defaults where not given; job files under <out>/.submitit."""
    defaults = SlurmOptions()
    return SlurmOptions(partition=args.partition, time_min=parse_time(args.time) if args.time else defaults.time_min,
                        share=gpu_share(args.gpus_per_cell, args.cells_per_gpu),
                        cpus_per_cell=int(args.cpus_per_cell or defaults.cpus_per_cell),
                        mem_mb=parse_mem(args.mem) if args.mem else None,
                        sbatch=tuple(parse_sbatch(tuple(args.sbatch or ())).items()),
                        max_requeues=defaults.max_requeues if args.max_requeues is None else args.max_requeues,
                        executor=args.slurm_executor or defaults.executor, folder=args.out.resolve() / SUBMITIT_DIR)


def launch(args: argparse.Namespace, statuses: dict[Cell, Status], extra: list[str], display: GridDisplay) -> None:
    """Run the pending cells with the chosen launcher."""
    share = gpu_share(args.gpus_per_cell, args.cells_per_gpu)
    if args.launcher == "local":
        run_local(statuses, extra, display, args.max_parallel, share, RETRIES if args.retries is None else args.retries)
    elif args.launcher == "slurm":
        run_slurm(statuses, extra, display, slurm_options(args))
    else:
        defaults = RayOptions()
        run_ray(statuses, extra, display, RayOptions(
            address=args.address, share=share,
            cpus_per_cell=defaults.cpus_per_cell if args.cpus_per_cell is None else args.cpus_per_cell,
            max_retries=defaults.max_retries if args.max_retries is None else args.max_retries))


def interrupt(signum: int, frame: object) -> NoReturn:
    """SIGINT / SIGTERM handler: raise KeyboardInterrupt (the launchers stop their fits)."""
    raise KeyboardInterrupt


def write_report(runs: list[Path], out: Path) -> int:
    """`jedi report` over the runs into `<out>/report.json`, `report.md`, `plots/`; a refusal is its one-line reason, 2."""
    from jedi.scoring.report import main as report_main

    if not runs:
        print("jedi ablate: no finished runs to report", file=sys.stderr)
        return EXIT_BAD_INPUT
    argv = ["--runs", *map(str, runs), "--json", str(out / "report.json"), "--markdown", str(out / "report.md"),
            "--plots", str(out / "plots"), "--quiet"]
    status = report_main(argv)
    if status != 0:
        print("jedi ablate: no report written (the reason is above)", file=sys.stderr)
    return status


def summarize(statuses: dict[Cell, Status]) -> int:
    """Print the cells' counts and each failed cell with its fit.log; 0 if none failed, else 1."""
    failed = [(cell, status) for cell, status in statuses.items() if status.state == FAILED]
    print(f"jedi ablate: {len(statuses)} cells: {counts(statuses)}")
    for cell, status in failed:
        print(f"  {status.label}: {cell.name}, see {cell.log}")
    return EXIT_FAILED if failed else 0


def exit_with(status: int) -> int:
    """Print the exit status and return it."""
    print(f"jedi ablate: exit status {status}")
    return status


def run(args: argparse.Namespace, extra: list[str]) -> int:
    """Validate everything (each variant's fit config too), then dry-run, report, or run the grid and report over it."""
    check_args(args, extra)
    resolve_configs(args)
    if args.launcher == "ray":
        import_ray()
    elif args.launcher == "slurm":
        import_submitit()
        slurm_options(args)  # --time, --mem, --sbatch parse
    out = args.out.resolve()
    if args.report and args.variants is None:
        if not out.is_dir():
            raise GridError(f"--report: {args.out} is not a directory")
        return write_report([out], out)
    cells = grid_cells(args)
    if args.report:
        return write_report([cell.run_dir for cell in cells if is_finished(cell)], out)
    statuses = {cell: Status(SKIPPED if is_finished(cell) else PENDING) for cell in cells}
    check_cell_configs([cell for cell, status in statuses.items() if status.state == PENDING], extra)
    console = Console()
    if args.dry_run:
        print_dry_run(console, statuses, extra)
        return 0
    # Ctrl-C and SIGTERM both stop the grid, also when started from a script that ignores SIGINT (`cmd &`)
    previous = {sig: signal.signal(sig, interrupt) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        with GridDisplay(statuses, console) as display:
            if any(status.state == PENDING for status in statuses.values()):
                launch(args, statuses, extra, display)
                display.refresh()
    except KeyboardInterrupt:
        summarize(statuses)
        print("jedi ablate: interrupted; run the same command again to resume", file=sys.stderr)
        return exit_with(EXIT_INTERRUPTED)
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    write_report([cell.run_dir for cell in cells if is_finished(cell)], out)
    return exit_with(summarize(statuses))


def main(argv: list[str]) -> int:
    """Run `jedi ablate ARGS [-- FIT ARGS]`; bad input is a one-line error and exit status 2, with nothing started."""
    own, extra = split_extra(argv)
    try:
        return run(build_parser().parse_args(own), extra)
    except (GridError, UnknownGameError) as e:
        print(f"jedi ablate: error: {e}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except RayStartError as e:
        print(f"jedi ablate: error: {e}", file=sys.stderr)
        return EXIT_FAILED
