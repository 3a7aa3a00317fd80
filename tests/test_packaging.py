"""pyproject.toml declares every third-party import of jedi/, tools/ and tests/, and every core dependency is used."""

from __future__ import annotations

import ast
import re
import sys
from functools import cache
from importlib.metadata import packages_distributions
from pathlib import Path

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    import tomli as tomllib

ROOT = Path(__file__).resolve().parents[1]
PROJECT = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
# Core dependencies that jedi/ never imports but needs at run time (tensorboard is imported: jedi dream writes to it).
RUNTIME_ONLY: set[str] = set()
TOOL_MODULES = {"tools"}  # the checkout's tools/ package, which tests and tools import
DIAMOND_MODULES = {"agent", "data", "envs", "models", "utils"}  # DIAMOND's code, from tools' --diamond-src checkout
BACKPORTS = {"tomli"}  # tomllib on Python 3.10 (this file), a dev dependency there only


def normalize(name: str) -> str:
    """A distribution name as PEP 503 compares them: `PyYAML` -> `pyyaml`, `ale_py` -> `ale-py`."""
    return re.sub(r"[-_.]+", "-", name).lower()


def requirement_names(requirements: list[str]) -> set[str]:
    """The distribution names of PEP 508 requirement strings."""
    return {normalize(re.match(r"[A-Za-z0-9._-]+", r).group()) for r in requirements}


CORE = requirement_names(PROJECT["dependencies"])
EXTRAS = {extra: requirement_names(reqs) for extra, reqs in PROJECT["optional-dependencies"].items()}


class Imports(ast.NodeVisitor):
    """The top-level names of a module's absolute imports: those at module level, and those inside functions."""

    def __init__(self) -> None:
        self.module_level: set[str] = set()
        self.in_functions: set[str] = set()
        self.depth = 0

    def add(self, name: str) -> None:
        """Record the top-level package of an imported dotted name."""
        (self.in_functions if self.depth else self.module_level).add(name.split(".")[0])

    def visit_Import(self, node: ast.Import) -> None:
        """`import a.b`."""
        for alias in node.names:
            self.add(alias.name)

    def visit_ImportFrom(self, node: ast.ImportFrom) -> None:
        """`from a.b import c` (relative imports are the package's own)."""
        if node.level == 0 and node.module:
            self.add(node.module)

    def visit_FunctionDef(self, node: ast.FunctionDef | ast.AsyncFunctionDef) -> None:
        """Imports inside a function run only when it is called."""
        self.depth += 1
        self.generic_visit(node)
        self.depth -= 1

    visit_AsyncFunctionDef = visit_FunctionDef


def third_party(root: Path, own: set[str]) -> tuple[dict[str, set[str]], dict[str, set[str]]]:
    """Third-party top-level modules imported under `root`, at module level and inside functions, with their files."""
    module_level: dict[str, set[str]] = {}
    in_functions: dict[str, set[str]] = {}
    for path in sorted(root.rglob("*.py")):
        imports = Imports()
        imports.visit(ast.parse(path.read_text(), str(path)))
        for found, names in ((module_level, imports.module_level), (in_functions, imports.in_functions)):
            for name in names - own - set(sys.stdlib_module_names):
                found.setdefault(name, set()).add(str(path.relative_to(root.parent)))
    return module_level, in_functions


@cache
def installed() -> dict[str, list[str]]:
    """Top-level module -> the installed distributions that provide it."""
    return packages_distributions()


def distributions(module: str) -> set[str]:
    """The installed distributions that provide a top-level module; for one not installed here (an extra's, where the
    extra is not installed), the distribution of the module's own name, as each extra's package is named (`ray`,
    `submitit`, `imageio`, `pygame`)."""
    return {normalize(d) for d in installed().get(module, [])} or {normalize(module)}


def undeclared(imports: dict[str, set[str]], declared: set[str]) -> dict[str, str]:
    """Each imported module no declared distribution provides, with where it is imported and who provides it."""
    missing = {}
    for module, files in sorted(imports.items()):
        provided = distributions(module)
        if not provided & declared:
            missing[module] = f"{', '.join(sorted(provided))} (imported in {sorted(files)[0]})"
    return missing


def test_every_import_of_the_package_is_a_declared_dependency():
    module_level, in_functions = third_party(ROOT / "jedi", own={"jedi"})
    assert undeclared(module_level, CORE) == {}  # an extra's package only inside a function (ray)
    assert undeclared(in_functions, CORE.union(*EXTRAS.values())) == {}


def test_every_core_dependency_is_imported_by_the_package_or_needed_at_run_time():
    module_level, in_functions = third_party(ROOT / "jedi", own={"jedi"})
    imported = set().union(*map(distributions, module_level.keys() | in_functions.keys()))
    assert CORE - imported - RUNTIME_ONLY == set()
    assert RUNTIME_ONLY <= CORE and not RUNTIME_ONLY & imported  # the allow-list names only unimported dependencies


def test_the_tools_and_tests_imports_are_declared_in_their_extras():
    tools = third_party(ROOT / "tools", own={"jedi"} | TOOL_MODULES | DIAMOND_MODULES)
    assert undeclared(tools[0] | tools[1], CORE | EXTRAS["tools"]) == {}
    tests = third_party(ROOT / "tests", own={"jedi", "tests"} | TOOL_MODULES | BACKPORTS)
    # tests of an optional extra (ray, dream) import it only where it is installed
    assert undeclared(tests[0] | tests[1], CORE | EXTRAS["dev"] | EXTRAS["tools"] | EXTRAS["ray"] | EXTRAS["dream"]) == {}


def test_an_undeclared_import_fails_the_check(tmp_path):
    (tmp_path / "module.py").write_text("import yaml\nimport numpy\n\ndef f():\n    import ray\n")
    module_level, in_functions = third_party(tmp_path, own=set())
    assert set(undeclared(module_level, CORE)) == {"yaml"}  # PyYAML is only in the tools extra
    assert set(undeclared(in_functions, CORE)) == {"ray"}
