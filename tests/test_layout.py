"""The package's layers: every `jedi.*` import of every module (function-local ones too) points down the data path."""

from __future__ import annotations

import ast
import re
from collections import Counter
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "jedi"
# The data path, bottom up: a part may import the parts of the tiers before its own (and the package root's version).
TIERS = (("games", "run"), ("envs",), ("datamodules",), ("models",), ("agent",), ("training",), ("dream",))
ALLOWED = {part: {p for earlier in TIERS[:i] for p in earlier} for i, tier in enumerate(TIERS) for part in tier}
ALLOWED |= {"scoring": {"games", "run"}, "ablate": {"games", "run", "scoring"}}  # numpy-light side branches
ALLOWED["cli"] = set(ALLOWED)  # the commands: anything but `python -m jedi`
ALLOWED["__main__"] = {"cli"}
# Basenames that more than one module has, on purpose: the Policy interface (envs) and the agent's (agent);
# a run's scores.json (run) and a method's scores (scoring).
SHARED_BASENAMES = {"policy.py", "scores.py"}
MODULE_STRING = re.compile(r"jedi(\.\w+)+")


def modules() -> list[Path]:
    """Every module of the package."""
    return sorted(PACKAGE.rglob("*.py"))


def module_name(path: Path) -> str:
    """`jedi/agent/agent.py` -> `jedi.agent.agent`; a package's `__init__.py` -> the package."""
    parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def part_of(name: str) -> str:
    """The layer a dotted `jedi.*` name belongs to: `jedi.agent.policy` -> `agent`; `jedi` alone -> `jedi`."""
    return name.split(".")[1] if "." in name else "jedi"


def is_module(name: str) -> bool:
    """Whether a dotted name is a module or package of jedi."""
    path = PACKAGE.parent.joinpath(*name.split("."))
    return path.with_suffix(".py").is_file() or (path / "__init__.py").is_file()


def jedi_imports(path: Path) -> set[str]:
    """The `jedi.*` names a module imports anywhere in it, and the module paths it names as strings (importlib)."""
    package = module_name(path) if path.name == "__init__.py" else module_name(path).rpartition(".")[0]
    names = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            names |= {alias.name for alias in node.names}
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:  # relative: from the module's package, one level up per extra dot
                anchor = package.split(".")[:len(package.split(".")) - node.level + 1]
                base = ".".join([*anchor, *([base] if base else [])])
            for alias in node.names:  # `from jedi import games` imports the module jedi.games
                names.add(f"{base}.{alias.name}" if is_module(f"{base}.{alias.name}") else base)
        elif isinstance(node, ast.Constant) and isinstance(node.value, str) and MODULE_STRING.fullmatch(node.value):
            if is_module(node.value):
                names.add(node.value)
    return {name for name in names if name == "jedi" or name.startswith("jedi.")}


def test_every_part_of_the_package_has_a_layer():
    parts = {part_of(module_name(path)) for path in modules()} - {"jedi"}
    assert parts == set(ALLOWED), f"place {sorted(parts - set(ALLOWED))} in TIERS or ALLOWED"


@pytest.mark.parametrize("path", modules(), ids=lambda p: str(p.relative_to(PACKAGE.parent)))
def test_imports_stay_below_the_module(path):
    part = part_of(module_name(path))
    allowed = ALLOWED.get(part, set()) | {part, "jedi"}
    upward = sorted(name for name in jedi_imports(path) if part_of(name) not in allowed)
    assert not upward, f"{part} may import only {sorted(allowed)}; {path.name} imports {upward}"


def test_module_basenames_are_unique():
    counts = Counter(path.name for path in modules() if path.name != "__init__.py")
    assert {name for name, n in counts.items() if n > 1} == SHARED_BASENAMES


def imports_closure(name: str) -> set[str]:
    """Every `jedi.*` module that importing module `name` reaches, through the modules it imports (transitively)."""
    seen, todo = set(), [name]
    while todo:
        current = todo.pop()
        path = PACKAGE.parent.joinpath(*current.split("."))
        path = path / "__init__.py" if path.is_dir() else path.with_suffix(".py")
        for imported in jedi_imports(path) - seen:
            if is_module(imported):
                seen.add(imported)
                todo.append(imported)
    return seen


def test_the_world_models_loss_depends_on_neither_the_diagnostics_nor_the_replay():
    reached = imports_closure("jedi.agent.world_model")
    assert "jedi.models.dynamics" in reached  # the closure follows imports (a check that can see an arrow)
    assert not {name for name in reached if name == "jedi.agent.open_loop" or name.startswith("jedi.datamodules")}
