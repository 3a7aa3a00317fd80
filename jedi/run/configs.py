"""The configs shipped with the package (the repository's configs/) and the `--config` names that pick one."""

from __future__ import annotations

from importlib.resources import files
from pathlib import Path

CONFIG_SUFFIXES = (".yaml", ".yml")
PREFIX = "configs/"  # `configs/jedi.yaml`, as the docs write it, names the shipped config outside a checkout too


class ConfigNotFoundError(FileNotFoundError):
    """A config name that is neither an existing file nor a shipped config; the message lists the shipped ones."""


def shipped_dir() -> Path:
    """The shipped configs: `jedi/configs` in the package (in a checkout, a link to the top-level configs/)."""
    return Path(str(files("jedi") / "configs")).resolve()


def shipped_configs() -> list[str]:
    """The shipped configs' names, relative to their directory: `jedi.yaml`, ..., `ablations/mse.yaml`, ..."""
    root = shipped_dir()
    names = [p.relative_to(root).as_posix() for p in root.rglob("*") if p.suffix in CONFIG_SUFFIXES]
    return sorted(names, key=lambda name: (name.count("/"), name))


def shipped_path(name: str) -> Path | None:
    """The shipped config `name` names (`debug.yaml`, `ablations/mse.yaml`, either with `configs/` before it), or None."""
    name = name.removeprefix(PREFIX)
    return shipped_dir() / name if name in shipped_configs() else None


def resolve_config(value: str) -> str:
    """A `--config` value: an existing file or a non-file value as given, else the shipped config it names.

    Raises ConfigNotFoundError for a `.yaml`/`.yml` value that is neither a file nor a shipped config.
    """
    if Path(value).is_file() or not value.endswith(CONFIG_SUFFIXES):  # jsonargparse also takes inline YAML
        return value
    path = shipped_path(value)
    if path is None:
        raise ConfigNotFoundError(f"{value}: no such config file, nor a shipped config ({', '.join(shipped_configs())})")
    return str(path)


def shipped_dirs() -> list[str]:
    """The shipped configs' subdirectories: `ablations`."""
    return sorted({Path(name).parent.as_posix() for name in shipped_configs()} - {"."})


def resolve_config_dir(value: Path) -> Path:
    """A directory of configs: an existing one as given, else the shipped one it names (`configs/ablations`)."""
    if value.is_dir():
        return value
    name = value.as_posix().removeprefix(PREFIX).rstrip("/")
    if name not in shipped_dirs():
        shipped = ", ".join(PREFIX + d for d in shipped_dirs())
        raise ConfigNotFoundError(f"{value}: no such directory, nor a shipped one ({shipped})")
    return shipped_dir() / name
