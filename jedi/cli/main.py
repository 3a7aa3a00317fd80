"""The `jedi` command: dispatches each subcommand to its module, importing only what it needs."""

from __future__ import annotations

import importlib
import sys

from jedi import __version__
from jedi.run.parent import die_with_parent, ignore_signals

# subcommand -> (module with a `main(argv) -> int`, one-line help)
COMMANDS = {
    "fit": ("jedi.cli.fit", "train an agent: `jedi fit --config configs/jedi.yaml`; resume with `--ckpt_path last`"),
    "evaluate": ("jedi.cli.fit", "the test protocol on a checkpoint: N episodes, scores.json, --record K GIFs"),
    "ablate": ("jedi.ablate.command", "run a grid of variants x games x seeds (skip finished, resume the rest), then report"),
    "dream": ("jedi.cli.dream", "the world model's imagination from real contexts: video, per-step numbers (probe decoder)"),
    "report": ("jedi.scoring.report", "score methods on Atari100k: HNS aggregates, AO/HO subsets, Sym-HNS, CIs, plots"),
}


LIGHTNING_COMMANDS = ("fit", "evaluate")  # LightningCLI subcommands: their module reads the subcommand itself


def usage() -> str:
    """The top-level help text."""
    lines = [f"usage: jedi COMMAND [options]   (jedi-mbrl {__version__})", "", "commands:"]
    lines += [f"  {name:<10} {text}" for name, (_, text) in COMMANDS.items()]
    lines += ["", "`jedi COMMAND --help` describes a command's options."]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    """Run `jedi COMMAND ...`; exit status 2 for an unknown command."""
    die_with_parent()
    ignore_signals()
    argv = sys.argv[1:] if argv is None else argv
    if not argv or argv[0] in ("-h", "--help"):
        print(usage())
        return 0 if argv else 2
    if argv[0] == "--version":
        print(f"jedi-mbrl {__version__}")
        return 0
    if argv[0] not in COMMANDS:
        print(f"jedi: error: unknown command {argv[0]!r}\n\n{usage()}", file=sys.stderr)
        return 2
    module = importlib.import_module(COMMANDS[argv[0]][0])
    return module.main(argv if argv[0] in LIGHTNING_COMMANDS else argv[1:])


def console() -> None:
    """Console-script entry point: exits with main()'s status."""
    sys.exit(main())
