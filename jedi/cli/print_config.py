"""`--print_config[=flags]`, printed after the run's values are filled in (jsonargparse prints before)."""

from __future__ import annotations

import sys
from typing import Any, NoReturn

from jsonargparse import ArgumentParser, Namespace

from jedi.cli.parse_errors import ConfigError

OPTION = "--print_config"
FLAGS = {"skip_default": "skip_default", "skip_unset": "skip_unset", "comments": "with_comments"}  # -> dump()'s


def split_print_config(args: list[str]) -> tuple[list[str], dict[str, bool] | None]:
    """`args` without `--print_config[=flags]`, and the dump options its flags ask for (None: not given)."""
    rest, options = [], None
    for arg in args:
        name, _, flags = arg.partition("=")
        if name != OPTION:
            rest.append(arg)
            continue
        options = {}
        for flag in filter(None, flags.split(",")):
            if flag not in FLAGS:
                raise ConfigError(f"invalid flag {flag!r} for {OPTION} (flags: {', '.join(FLAGS)})")
            options[FLAGS[flag]] = True
    return rest, options


def print_config(parser: ArgumentParser, cfg: Namespace, options: dict[str, Any]) -> NoReturn:
    """Write `cfg` to stdout as the run's config.yaml holds it (nulls included), and exit with status 0."""
    sys.stdout.write(parser.dump(cfg, **({"skip_unset": False} | options)))
    raise SystemExit(0)
