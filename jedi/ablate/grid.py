"""The grid: cells (variant, game, seed) from the command-line lists, each cell's run directory and `jedi fit` command."""

from __future__ import annotations

import sys
from dataclasses import dataclass
from pathlib import Path

from jedi.games import resolve_game
from jedi.run.scores import SCORES_FILE
from jedi.scoring.subsets import derive_split

BASE_VARIANT = "jedi"  # the base config alone, no variant config
SUBSETS = {"ao": "agent_optimal", "ho": "human_optimal", "all": "all"}
LOG_FILE = "fit.log"
GRID_FLAGS = ("--config", "--data.game", "--seed_everything", "--trainer.default_root_dir", "--ckpt_path")


class GridError(ValueError):
    """Bad input for the grid: an unknown variant or game, bad seeds, a missing config."""


@dataclass(frozen=True)
class Cell:
    """One run of the grid: `configs` (base, then the variant's) fitted on `game` with `seed` into `run_dir`."""

    variant: str
    game: str
    seed: int
    run_dir: Path
    configs: tuple[Path, ...]

    @property
    def name(self) -> str:
        """`variant/Game-seedS`, the cell's path under the grid's output directory."""
        return f"{self.variant}/{self.game}-seed{self.seed}"

    @property
    def log(self) -> Path:
        """The cell's fit.log (stdout and stderr of every attempt, appended)."""
        return self.run_dir / LOG_FILE

    @property
    def scores(self) -> Path:
        """The run's scores.json, written when the fit finished."""
        return self.run_dir / SCORES_FILE

    @property
    def last_checkpoint(self) -> Path:
        """The run's last.ckpt, written (atomically) every epoch."""
        return self.run_dir / "checkpoints" / "last.ckpt"


def parse_seeds(text: str) -> tuple[int, ...]:
    """Seeds from `1-5`, `1,3,7`, `3` or a mix (`1-3,7`), in order, without repeats."""
    seeds: list[int] = []
    for part in text.split(","):
        lo, sep, hi = part.strip().partition("-")
        if not lo.isdigit() or (sep and not hi.isdigit()) or (sep and int(hi) < int(lo)):
            raise GridError(f"--seeds {text!r}: expected non-negative integers like 1-5, 1,3,7 or 3")
        seeds += range(int(lo), int(hi if sep else lo) + 1)
    return tuple(dict.fromkeys(seeds))


def parse_games(text: str) -> tuple[str, ...]:
    """Canonical game names from a comma-separated list (Catch included), or the paper's subset AO, HO or all."""
    subset = SUBSETS.get(text.strip().lower())
    if subset:
        return derive_split().games_of(subset)
    names = [part.strip() for part in text.split(",") if part.strip()]
    if not names:
        raise GridError(f"--games {text!r}: expected game names, AO, HO or all")
    return tuple(dict.fromkeys(resolve_game(name) for name in names))


def available_variants(configs_dir: Path) -> list[str]:
    """`jedi` (the base config alone), then every `<variant>.yaml` in the configs directory."""
    return [BASE_VARIANT, *sorted(p.stem for p in configs_dir.glob("*.yaml"))]


def parse_variants(text: str, configs_dir: Path) -> tuple[str, ...]:
    """Variant names from a comma-separated list, each `jedi` or a `<variant>.yaml` in the configs directory."""
    names = tuple(dict.fromkeys(part.strip() for part in text.split(",") if part.strip()))
    available = available_variants(configs_dir)
    unknown = [name for name in names if name not in available]
    if unknown or not names:
        raise GridError(f"unknown variant {', '.join(unknown) or repr(text)}; available in {configs_dir}: {', '.join(available)}")
    return names


def variant_configs(variant: str, base: Path, configs_dir: Path) -> tuple[Path, ...]:
    """The configs of a variant's `jedi fit`, in merge order: the base, then the variant's own (none for `jedi`)."""
    return (base,) if variant == BASE_VARIANT else (base, configs_dir / f"{variant}.yaml")


def expand_grid(variants: tuple[str, ...], games: tuple[str, ...], seeds: tuple[int, ...], *, out: Path, base: Path,
                configs_dir: Path) -> list[Cell]:
    """Every (variant, game, seed) cell, variant-major, each in `<out>/<variant>/<Game>-seed<S>`."""
    return [Cell(v, g, s, out / v / f"{g}-seed{s}", variant_configs(v, base, configs_dir))
            for v in variants for g in games for s in seeds]


def is_finished(cell: Cell) -> bool:
    """Whether the cell's run finished (its scores.json exists): the grid skips it."""
    return cell.scores.is_file()


def resumes(cell: Cell) -> bool:
    """Whether the cell's next fit resumes: a last.ckpt exists and the run has not finished."""
    return cell.last_checkpoint.is_file() and not is_finished(cell)


def fit_arguments(cell: Cell, extra: list[str], resume: bool) -> list[str]:
    """The arguments of the cell's `jedi fit`: its configs, game, seed and run directory, `--ckpt_path` if `resume`."""
    args = [arg for config in cell.configs for arg in ("--config", str(config))]
    args += ["--data.game", cell.game, "--seed_everything", str(cell.seed), "--trainer.default_root_dir", str(cell.run_dir)]
    return args + (["--ckpt_path", str(cell.last_checkpoint)] if resume else []) + extra


def cell_command(cell: Cell, extra: list[str]) -> list[str]:
    """The cell's `jedi fit` command; it resumes from last.ckpt when the run has one and has not finished."""
    return [sys.executable, "-m", "jedi", "fit", *fit_arguments(cell, extra, resumes(cell))]


def check_extra(extra: list[str]) -> None:
    """Refuse extra `jedi fit` arguments that the grid sets itself (configs, game, seed, run directory, checkpoint)."""
    for arg in extra:
        if arg.split("=", 1)[0] in GRID_FLAGS:
            raise GridError(f"extra argument {arg.split('=', 1)[0]} is set by the grid for every cell; leave it out")
