"""`jedi report`: score methods on Atari100k with the paper's protocol (tables, JSON, Markdown, plots)."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from jedi.games import UnknownGameError
from jedi.scoring.bootstrap import DEFAULT_CONFIDENCE, DEFAULT_REPS
from jedi.scoring.curves import read_curves
from jedi.scoring.features import feature_means
from jedi.scoring.improvement import probability_of_improvement
from jedi.scoring.io import ScoreFileError, group_runs, load_baselines, read_run_dirs, read_score_file
from jedi.scoring.scores import MethodScores
from jedi.scoring.subsets import DEFAULT_THRESHOLD, Split, derive_split
from jedi.scoring.summary import IncompleteScoresError, subset_games, summarize_all
from jedi.scoring.tables import Table, asymmetry_table, feature_table, improvement_table, print_rich, subset_table, to_markdown

EXIT_BAD_INPUT = 2


class ReportError(ValueError):
    """Bad input to `jedi report` that is not a file's fault (names, options)."""


def build_parser() -> argparse.ArgumentParser:
    """The `jedi report` argument parser."""
    p = argparse.ArgumentParser(
        prog="jedi report",
        description="Score methods on Atari100k: HNS aggregates on the full benchmark and on the Agent-Optimal / "
        "Human-Optimal subsets, Sym-HNS, stratified-bootstrap CIs, tables and plots.",
    )
    src = p.add_argument_group("inputs (any mix)")
    src.add_argument("--baselines", action="store_true", help="include the paper's seven methods (shipped with the package)")
    src.add_argument("--scores", nargs="+", type=Path, default=[], metavar="PATH",
                     help='score files: CSV with columns method,game,seed,score (raw) or hns; JSON {"Game": [score_seed1, ...]}')
    src.add_argument("--name", help="method name for the --scores files (default: JSON file stem, CSV method column)")
    src.add_argument("--runs", nargs="+", type=Path, default=[], metavar="DIR", help="run directories, searched for scores.json")
    src.add_argument("--rename", nargs="+", default=[], metavar="OLD=NEW", help="rename methods read from --scores/--runs")
    src.add_argument("--methods", help="comma-separated methods to keep, in this order (default: all)")
    opt = p.add_argument_group("protocol")
    opt.add_argument("--threshold", type=float, default=DEFAULT_THRESHOLD,
                     help="average-agent HNS above which a game is Agent-Optimal (default: %(default)s)")
    opt.add_argument("--reps", type=int, default=DEFAULT_REPS, help="bootstrap resamples (default: %(default)s)")
    opt.add_argument("--seed", type=int, default=0, help="bootstrap seed (default: %(default)s)")
    opt.add_argument("--confidence", type=float, default=DEFAULT_CONFIDENCE, help="CI level (default: %(default)s)")
    opt.add_argument("--compare", metavar="METHOD", help="also print the probability that METHOD improves on each other method")
    out = p.add_argument_group("outputs")
    out.add_argument("--json", type=Path, metavar="FILE", help="write every aggregate as JSON")
    out.add_argument("--markdown", type=Path, metavar="FILE", help="write the tables as Markdown")
    out.add_argument("--plots", type=Path, metavar="DIR", help="write the paper's figures as PNGs (with --runs, also the "
                     "learning curves from the runs' evaluations.csv)")
    out.add_argument("--quiet", action="store_true", help="no terminal tables")
    return p


def _renames(pairs: list[str]) -> dict[str, str]:
    """{OLD: NEW} from `OLD=NEW` strings."""
    table = {}
    for pair in pairs:
        old, sep, new = pair.partition("=")
        if not sep or not old or not new:
            raise ReportError(f"--rename expects OLD=NEW, got {pair!r}")
        table[old] = new
    return table


def collect_methods(args: argparse.Namespace) -> list[MethodScores]:
    """Every method named by the inputs, baselines first, user methods renamed and filtered."""
    runs = [r for path in args.scores for r in read_score_file(path, args.name)] + read_run_dirs(args.runs)
    renames = _renames(args.rename)
    user = [MethodScores(renames.get(m.name, m.name), m.game_means, m.runs) for m in group_runs(runs)] if runs else []
    baselines = load_baselines() if args.baselines else []
    clash = {m.name for m in baselines} & {m.name for m in user}
    if clash:
        name = sorted(clash)[0]
        raise ReportError(f"method {name!r} from your scores clashes with the shipped baseline {name}; use --rename {name}=NEW")
    methods = baselines + user
    if not methods:
        raise ReportError("nothing to report: pass --baselines, --scores PATH or --runs DIR")
    if args.methods:
        by_name = {m.name: m for m in methods}
        wanted = [n.strip() for n in args.methods.split(",") if n.strip()]
        unknown = [n for n in wanted if n not in by_name]
        if unknown:
            raise ReportError(f"--methods: unknown method(s) {', '.join(unknown)}; known: {', '.join(by_name)}")
        methods = [by_name[n] for n in wanted]
    return methods


def _warn_incomplete(methods: list[MethodScores], split: Split) -> None:
    """Name the games each method lacks in each subset (its aggregates use the games it has)."""
    for m in methods:
        for subset in ("agent_optimal", "human_optimal"):
            present, missing = subset_games(m, split, subset)
            if missing and present:
                print(f"note: {m.name} lacks {len(missing)} {subset} game(s): {', '.join(missing)}", file=sys.stderr)


def _improvements(methods: list[MethodScores], reference: str, args: argparse.Namespace) -> Table:
    """P(reference > X) against every other method with runs."""
    by_name = {m.name: m for m in methods}
    if reference not in by_name or not by_name[reference].has_runs:
        raise ReportError(f"--compare: {reference!r} is not a method with run-level scores; known: {', '.join(by_name)}")
    results = {
        m.name: probability_of_improvement(by_name[reference], m, reps=args.reps, seed=args.seed, confidence=args.confidence)
        for m in methods
        if m.name != reference and m.has_runs
    }
    return improvement_table(reference, results, args.confidence)


def write_learning_curves(args: argparse.Namespace) -> list[Path]:
    """The learning-curve figures of the `--runs` that have an evaluations.csv, into `--plots` (drawn before the
    scoring, so that runs of a few games, or of Catch, get their curves too)."""
    curves = read_curves(args.runs)
    if not curves:
        return []
    from jedi.scoring.curve_plots import write_curve_plots

    return write_curve_plots(curves, args.plots, reps=args.reps, seed=args.seed, confidence=args.confidence)


def run(args: argparse.Namespace) -> None:
    """Load, score and write everything `args` asks for."""
    if args.reps < 1 or not 0 < args.confidence < 1:
        raise ReportError("--reps must be >= 1 and --confidence in (0, 1)")
    curve_plots = write_learning_curves(args) if args.plots else []
    methods = collect_methods(args)
    split = derive_split(args.threshold)
    if not split.agent_optimal or not split.human_optimal:
        raise ReportError(f"--threshold {args.threshold} leaves a subset without games")
    summary = summarize_all(methods, split, reps=args.reps, seed=args.seed, confidence=args.confidence)
    _warn_incomplete(methods, split)
    tables = [subset_table(summary, s, args.confidence) for s in ("all", "agent_optimal", "human_optimal")]
    tables += [asymmetry_table(summary, args.confidence), feature_table(feature_means(methods))]
    if args.compare:
        tables.append(_improvements(methods, args.compare, args))
    if not args.quiet:
        print_rich(tables)
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(summary, indent=2) + "\n")
        print(f"wrote {args.json}", file=sys.stderr)
    if args.markdown:
        args.markdown.parent.mkdir(parents=True, exist_ok=True)
        args.markdown.write_text(to_markdown(tables))
        print(f"wrote {args.markdown}", file=sys.stderr)
    if args.plots:
        from jedi.scoring.plots import write_plots

        paths = write_plots(methods, split, summary, args.plots, reps=args.reps, seed=args.seed, confidence=args.confidence)
        for path in curve_plots + paths:
            print(f"wrote {path}", file=sys.stderr)


def main(argv: list[str] | None = None) -> int:
    """Entry point of `jedi report`; bad input gives a one-line error and exit status 2."""
    args = build_parser().parse_args(argv)
    try:
        run(args)
    except (ScoreFileError, UnknownGameError, IncompleteScoresError, ReportError) as e:
        print(f"jedi report: error: {e}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except OSError as e:
        print(f"jedi report: error: {e.filename or ''}: {e.strerror or e}", file=sys.stderr)
        return EXIT_BAD_INPUT
    return 0
