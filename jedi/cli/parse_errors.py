"""One-line messages for what the `jedi fit` / `jedi evaluate` parser rejects, with a did-you-mean for unknown keys."""

from __future__ import annotations

import difflib
import importlib
import inspect
import re
from argparse import ArgumentParser
from collections.abc import Iterable

UNRECOGNIZED = re.compile(r"^unrecognized arguments: (.*)$", re.S)
NOT_ACCEPTED = re.compile(r"^(?:Subcommand '[^']+'|Group '([^']+)') does not accept option '([^']+)'$")
CLASS_OPTION = re.compile(r'^Parser key "([^"]+)":.*?class_path \'([^\']+)\':\s*Option \'([^\']+)\' is not accepted', re.S)
LINK = re.compile(r"^Call to compute_fn of link '\w+\(([^)]*)\) --> [^']*' with args \(.*?\) failed: (.*)$", re.S)
VALUE = re.compile(r'^Parser key "([^"]+)":\s*(.*)$', re.S)
UNION_ERRORS = re.compile(r"Errors:\n(.*?)\n\s*Given value type: .*?\n\s*Given value: (.*)$", re.S)


class ConfigError(Exception):
    """A command line or config file the parser rejected, as one line."""


def one_line(text: str) -> str:
    """`text` with every run of whitespace (newlines and indents included) as one space."""
    return " ".join(text.split())


def parser_keys(parser: ArgumentParser) -> list[str]:
    """The dotted keys the parser accepts: its long options without the dashes."""
    return [option[2:] for action in parser._actions for option in action.option_strings if option.startswith("--")]


def class_keys(class_path: str) -> list[str]:
    """The init parameters of the class at `class_path` (none when it cannot be imported)."""
    module, _, name = class_path.rpartition(".")
    try:
        cls = getattr(importlib.import_module(module), name)
    except (ImportError, AttributeError, ValueError):
        return []
    return [p for p in inspect.signature(cls).parameters if p not in ("self", "args", "kwargs")]


def unknown_key(key: str, known: Iterable[str], where: str = "") -> str:
    """`unknown key 'KEY'`, the closest known key as a did-you-mean."""
    close = difflib.get_close_matches(key, list(known), n=1, cutoff=0.6)
    return f"unknown key '{key}'{f' in {where!r}' if where else ''}" + (f" (did you mean '{close[0]}'?)" if close else "")


def value_error(key: str, body: str) -> str:
    """`invalid value for 'KEY': ...`; of a Union's alternatives only those other than None are named."""
    union = UNION_ERRORS.search(body)
    if union:
        alternatives = [one_line(a) for a in re.split(r"(?:^|\n)\s*- ", union.group(1)) if a.strip()]
        reasons = [a for a in alternatives if a != "Expected a <class 'NoneType'>"] or alternatives
        body = f"{'; '.join(reasons)}. Got value: {union.group(2)}"
    return f"invalid value for '{key}': {one_line(body)}"


def error_line(message: str, keys: Iterable[str]) -> str:
    """One line for a jsonargparse error `message`; `keys`: the parser's keys, for a did-you-mean."""
    message = message.strip()
    if match := UNRECOGNIZED.match(message):
        options = [token[2:].split("=", 1)[0] for token in match.group(1).split() if token.startswith("--")]
        if options:
            return "; ".join(unknown_key(option, keys) for option in options)
    if match := NOT_ACCEPTED.match(message):
        group, option = match.groups()
        return unknown_key(f"{group}.{option}" if group else option, keys)
    if match := CLASS_OPTION.match(message):
        key, class_path, option = match.groups()
        return unknown_key(option, class_keys(class_path), where=key)
    if match := LINK.match(message):
        return f"invalid value for '{match.group(1)}': {one_line(match.group(2))}"
    if match := VALUE.match(message):
        return value_error(*match.groups())
    return one_line(message)
