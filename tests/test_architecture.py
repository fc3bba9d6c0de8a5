"""The import rules of docs/architecture.md, checked from the source with :mod:`ast`.

Every import counts: module-level, function-local and under ``if TYPE_CHECKING``, with
relative imports resolved. An import names the most specific project module it reaches
(``from a.b import c`` is an edge to ``a.b.c`` when that is a module, else to ``a.b``).
Rules: (a) no import cycle; (b) argparse and ``planner.cli`` only inside ``planner/cli/``;
(c) the model and the scenes import nothing of the other packages; (d) the method rooms
stay apart (only ``planner.methods`` brings them together); (e) ``planner.output`` imports
no method; (f) ``planner.core``, the base the rest stands on, imports none of the rooms built on
it (output, batch, cli, methods, options); (g) ``planner.independent``, the second check,
imports of the project only ``scenes.loaders`` and ``scenes.model`` (file reading), and only
``planner.cli`` imports it. No units: the quantities here are module names and line numbers.
"""

from __future__ import annotations

import ast
from collections.abc import Callable
from dataclasses import dataclass
from itertools import pairwise
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("tendril_model", "scenes", "planner")
METHOD_ROOMS = ("planner.heuristic", "planner.optimal")


@dataclass(frozen=True)
class Import:
    """One import statement's target as seen from ``module`` (``file``:``line``)."""

    module: str
    target: str
    file: str
    line: int
    local: bool          # inside a function body

    def __str__(self) -> str:
        where = "function-local " if self.local else ""
        return f"{self.file}:{self.line}: {where}import of {self.target}"


def module_name(root: Path, path: Path) -> str:
    """Dotted module name of ``path`` below ``root`` (a package's ``__init__`` is the package)."""
    parts = list(path.relative_to(root).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _resolve(module: str, is_package: bool, node: ast.ImportFrom) -> str:
    if node.level == 0:
        return node.module or ""
    base = module.split(".") if is_package else module.split(".")[:-1]
    base = base[: len(base) - (node.level - 1)]
    return ".".join(base + ([node.module] if node.module else []))


class _Collector(ast.NodeVisitor):
    def __init__(self, module: str, is_package: bool, file: str) -> None:
        self.module, self.is_package, self.file = module, is_package, file
        self.depth = 0
        self.found: list[tuple[str, list[str], int, bool]] = []   # (base, names, line, local)

    def _function(self, node: ast.AST) -> None:
        self.depth += 1
        self.generic_visit(node)
        self.depth -= 1

    visit_FunctionDef = visit_AsyncFunctionDef = visit_Lambda = _function

    def visit_Import(self, node: ast.Import) -> None:
        for alias in node.names:
            self.found.append((alias.name, [], node.lineno, self.depth > 0))

    def visit_ImportFrom(self, node: ast.ImportFrom) -> None:
        base = _resolve(self.module, self.is_package, node)
        self.found.append((base, [a.name for a in node.names], node.lineno, self.depth > 0))


def collect(root: Path, packages: tuple[str, ...] = PACKAGES) -> tuple[set[str], list[Import]]:
    """Every project module below ``root`` and every import in them."""
    files = {module_name(root, p): p for pkg in packages for p in sorted((root / pkg).rglob("*.py"))}
    imports = []
    for module, path in files.items():
        rel = str(path.relative_to(root))
        collector = _Collector(module, path.name == "__init__.py", rel)
        collector.visit(ast.parse(path.read_text(), filename=rel))
        for base, names, line, local in collector.found:
            targets = [f"{base}.{n}" for n in names if f"{base}.{n}" in files] or [base]
            imports += [Import(module, t, rel, line, local) for t in targets]
    return set(files), imports


def in_room(name: str, room: str) -> bool:
    """Is module ``name`` the package ``room`` or inside it?"""
    return name == room or name.startswith(room + ".")


def find_cycle(modules: set[str], imports: list[Import]) -> list[str] | None:
    """One import cycle among ``modules`` as a path ``[a, b, ..., a]``, or ``None``."""
    graph: dict[str, list[str]] = {m: [] for m in modules}
    for imp in imports:
        if imp.target in modules and imp.target != imp.module:
            graph[imp.module].append(imp.target)
    state: dict[str, int] = {}       # 1 on the current path, 2 done
    path: list[str] = []

    def visit(m: str) -> list[str] | None:
        state[m] = 1
        path.append(m)
        for n in sorted(set(graph[m])):
            if state.get(n) == 1:
                return path[path.index(n):] + [n]
            if n not in state and (cycle := visit(n)):
                return cycle
        path.pop()
        state[m] = 2
        return None

    for m in sorted(modules):
        if m not in state and (cycle := visit(m)):
            return cycle
    return None


# ----------------------------------------------------------------------------------------
# the rules: each returns its violations, one line each


def rule_no_cycle(modules: set[str], imports: list[Import]) -> list[str]:
    cycle = find_cycle(modules, imports)
    if cycle is None:
        return []
    steps = [next(i for i in imports if i.module == a and i.target == b) for a, b in pairwise(cycle)]
    return ["import cycle " + " -> ".join(cycle) + " (" + "; ".join(str(s) for s in steps) + ")"]


def rule_cli_only_in_cli(modules: set[str], imports: list[Import]) -> list[str]:
    return [str(i) for i in imports if not in_room(i.module, "planner.cli")
            and (in_room(i.target, "argparse") or in_room(i.target, "planner.cli"))]


def rule_model_and_scenes_standalone(modules: set[str], imports: list[Import]) -> list[str]:
    forbidden = {"tendril_model": ("scenes", "planner"), "scenes": ("tendril_model", "planner")}
    return [str(i) for i in imports for pkg, rooms in forbidden.items()
            if in_room(i.module, pkg) and any(in_room(i.target, r) for r in rooms)]


def rule_method_rooms_apart(modules: set[str], imports: list[Import]) -> list[str]:
    forbidden = {"planner.core": METHOD_ROOMS, "planner.heuristic": ("planner.optimal",),
                 "planner.optimal": ("planner.heuristic",)}
    out = [str(i) for i in imports for room, rooms in forbidden.items()
           if in_room(i.module, room) and any(in_room(i.target, r) for r in rooms)]
    # the registry, and the option schema that builds both methods' option objects
    for m in sorted(modules - {"planner.methods", "planner.options"}):
        if all(not in_room(m, r) and any(i.module == m and in_room(i.target, r) for i in imports)
               for r in METHOD_ROOMS):
            out.append(f"{m}: imports both {' and '.join(METHOD_ROOMS)} (only planner.methods and planner.options may)")
    return out


def rule_output_imports_no_method(modules: set[str], imports: list[Import]) -> list[str]:
    return [str(i) for i in imports if in_room(i.module, "planner.output")
            and any(in_room(i.target, r) for r in (*METHOD_ROOMS, "planner.methods"))]


CORE_ABOVE = ("planner.output", "planner.batch", "planner.cli", "planner.methods", "planner.options",
              "planner.simulate")


def rule_core_is_the_base(modules: set[str], imports: list[Import]) -> list[str]:
    return [str(i) for i in imports if in_room(i.module, "planner.core")
            and any(in_room(i.target, r) for r in CORE_ABOVE)]


INDEPENDENT = "planner.independent"
INDEPENDENT_MAY_IMPORT = ("scenes.loaders", "scenes.model", "scenes.record")


def rule_independent_check_apart(modules: set[str], imports: list[Import]) -> list[str]:
    """The independent check shares no code with the acceptance path beyond the scene's file
    reading, and nothing but the command line uses it."""
    out = []
    for i in imports:
        ours = any(in_room(i.target, p) for p in PACKAGES)
        if in_room(i.module, INDEPENDENT):
            if ours and not in_room(i.target, INDEPENDENT) and i.target not in INDEPENDENT_MAY_IMPORT:
                out.append(str(i))
        elif in_room(i.target, INDEPENDENT) and not in_room(i.module, "planner.cli"):
            out.append(str(i))
    return out


SIMULATE_MAY_NOT = (*METHOD_ROOMS, "planner.methods", "planner.options", "planner.batch")


def rule_simulate_stands_on_core_and_output(modules: set[str], imports: list[Import]) -> list[str]:
    """planner.simulate (the hardware-in-the-loop room) reads plan folders: no method, option schema or batch."""
    return [str(i) for i in imports if in_room(i.module, "planner.simulate")
            and any(in_room(i.target, r) for r in SIMULATE_MAY_NOT)]


Rule = Callable[[set[str], list[Import]], list[str]]
RULES: dict[str, Rule] = {
    "a_no_cycle": rule_no_cycle,
    "b_cli_only_in_cli": rule_cli_only_in_cli,
    "c_model_and_scenes_standalone": rule_model_and_scenes_standalone,
    "d_method_rooms_apart": rule_method_rooms_apart,
    "e_output_imports_no_method": rule_output_imports_no_method,
    "f_core_is_the_base": rule_core_is_the_base,
    "g_independent_check_apart": rule_independent_check_apart,
    "h_simulate_on_core_and_output": rule_simulate_stands_on_core_and_output,
}
# Rules that code in flight elsewhere still breaks (see the issue 15 report); strict, so the
# mark fails the suite once the code is fixed and must then be removed.
IN_FLIGHT: dict[str, str] = {}  # rule name -> why it is known to be broken for now (strict xfail)


@pytest.mark.parametrize("name", [
    pytest.param(n, marks=pytest.mark.xfail(strict=True, reason=IN_FLIGHT[n])) if n in IN_FLIGHT else n
    for n in RULES])
def test_import_rule(name: str) -> None:
    modules, imports = collect(ROOT)
    violations = RULES[name](modules, imports)
    assert not violations, f"{name}:\n  " + "\n  ".join(violations)


def test_the_source_is_found() -> None:
    modules, imports = collect(ROOT)
    assert {"tendril_model.kinematics", "scenes.collision", "planner.methods", "planner.cli.main",
            "planner.independent.check"} <= modules
    assert any(i.local for i in imports)


# ----------------------------------------------------------------------------------------
# the checker can fail


def _write(root: Path, files: dict[str, str]) -> None:
    for rel, text in files.items():
        path = root / rel
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text)


def test_checker_catches_a_cycle_and_forbidden_imports(tmp_path: Path) -> None:
    _write(tmp_path, {
        "tendril_model/__init__.py": "",
        "tendril_model/a.py": "from . import b\n",
        "tendril_model/b.py": "def f():\n    from tendril_model.c import g\n",
        "tendril_model/c.py": "from .a import x\nimport planner.core.x\n",
        "scenes/__init__.py": "",
        "planner/__init__.py": "",
        "planner/core/__init__.py": "",
        "planner/core/x.py": "from ..optimal import y\n",
        "planner/core/w.py": "def f():\n    from planner.output.plan_folder import plan_identity\n",
        "planner/optimal/__init__.py": "",
        "planner/optimal/y.py": "import argparse\n",
        "planner/output/__init__.py": "",
        "planner/output/z.py": "def f():\n    from planner import methods\n",
        "planner/methods.py": "",
    })
    modules, imports = collect(tmp_path)
    cycle = rule_no_cycle(modules, imports)
    assert len(cycle) == 1
    assert "tendril_model.a -> tendril_model.b -> tendril_model.c -> tendril_model.a" in cycle[0]
    assert "tendril_model/b.py:2: function-local import of tendril_model.c" in cycle[0]
    assert rule_cli_only_in_cli(modules, imports) == ["planner/optimal/y.py:1: import of argparse"]
    assert rule_model_and_scenes_standalone(modules, imports) == [
        "tendril_model/c.py:2: import of planner.core.x"]
    assert rule_method_rooms_apart(modules, imports) == ["planner/core/x.py:1: import of planner.optimal.y"]
    assert rule_output_imports_no_method(modules, imports) == [
        "planner/output/z.py:2: function-local import of planner.methods"]
    assert rule_core_is_the_base(modules, imports) == [
        "planner/core/w.py:2: function-local import of planner.output.plan_folder"]


def test_checker_passes_a_clean_tree(tmp_path: Path) -> None:
    _write(tmp_path, {
        "tendril_model/__init__.py": "from tendril_model.k import K\n",
        "tendril_model/k.py": "K = 1\n",
        "scenes/__init__.py": "",
        "planner/__init__.py": "",
        "planner/methods.py": "from planner import heuristic, optimal\n",
        "planner/heuristic/__init__.py": "from tendril_model import K\n",
        "planner/optimal/__init__.py": "",
        "planner/cli/__init__.py": "import argparse\nfrom planner.methods import *\n",
    })
    modules, imports = collect(tmp_path)
    assert all(not rule(modules, imports) for rule in RULES.values())


def test_checker_catches_the_independent_check_leaning_on_the_model(tmp_path: Path) -> None:
    _write(tmp_path, {
        "tendril_model/__init__.py": "",
        "tendril_model/kinematics.py": "",
        "scenes/__init__.py": "",
        "scenes/model.py": "",
        "scenes/loaders.py": "",
        "scenes/collision.py": "",
        "planner/__init__.py": "",
        "planner/core/__init__.py": "",
        "planner/core/evaluation.py": "def f():\n    from planner.independent import check\n",
        "planner/cli/__init__.py": "from planner.independent.check import x\n",
        "planner/independent/__init__.py": "",
        "planner/independent/check.py": ("import numpy\nfrom scenes.loaders import load_scene\n"
                                         "from scenes.model import Pose\nfrom . import frames\n"
                                         "from tendril_model.kinematics import K\n"
                                         "import scenes.collision\n"),
        "planner/independent/frames.py": "def f():\n    from planner.core.evaluation import clearance\n",
    })
    modules, imports = collect(tmp_path)
    assert rule_independent_check_apart(modules, imports) == [
        "planner/core/evaluation.py:2: function-local import of planner.independent.check",
        "planner/independent/check.py:5: import of tendril_model.kinematics",
        "planner/independent/check.py:6: import of scenes.collision",
        "planner/independent/frames.py:2: function-local import of planner.core.evaluation",
    ]
def test_checker_catches_the_simulate_room_reaching_a_method(tmp_path: Path) -> None:
    _write(tmp_path, {
        "tendril_model/__init__.py": "", "scenes/__init__.py": "", "planner/__init__.py": "",
        "planner/core/__init__.py": "", "planner/core/s.py": "import planner.simulate.run\n",
        "planner/simulate/__init__.py": "", "planner/simulate/run.py": "def f():\n    from planner import methods\n",
        "planner/methods.py": "",
    })
    modules, imports = collect(tmp_path)
    assert rule_simulate_stands_on_core_and_output(modules, imports) == [
        "planner/simulate/run.py:2: function-local import of planner.methods"]
    assert rule_core_is_the_base(modules, imports) == ["planner/core/s.py:1: import of planner.simulate.run"]
