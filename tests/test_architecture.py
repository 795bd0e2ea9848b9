"""Architecture rules of the package: the import graph of ``radarfly`` modules is acyclic, modules are small.

Every ``import`` statement of every module under ``src/radarfly`` counts: module level, inside functions
and under ``if TYPE_CHECKING:`` alike (a function-level import only defers a cycle, a type-only import
still couples the two modules). ``from radarfly.a import b`` is an edge to the submodule
``radarfly.a.b`` when that module exists, otherwise to ``radarfly.a``; importing a submodule also runs its
packages' ``__init__``, but that edge is Python's package mechanism, not a dependency of the importer, so
it is not added (a package's ``__init__`` importing its own submodules is the normal re-export).
"""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src"
PACKAGE = "radarfly"

#: The largest module the project allows, in lines (issue 11).
MAX_LINES = 500


def module_files() -> dict[str, Path]:
    """Dotted module name -> file, for every module of the package (``__init__`` is the package)."""
    out: dict[str, Path] = {}
    for path in sorted((SRC / PACKAGE).rglob("*.py")):
        parts = list(path.relative_to(SRC).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(parts)] = path
    return out


def _resolve_relative(module: str, is_package: bool, level: int, target: str | None) -> str:
    base = module.split(".") if is_package else module.split(".")[:-1]
    if level > 1:
        base = base[: len(base) - (level - 1)]
    return ".".join(base + ([target] if target else []))


def imports_of(module: str, path: Path, modules: set[str]) -> set[str]:
    """The package modules ``module`` imports anywhere in its source."""
    tree = ast.parse(path.read_text(), filename=str(path))
    return imports_in(tree, module, path.name == "__init__.py", modules)


def imports_in(tree: ast.AST, module: str, is_package: bool, modules: set[str]) -> set[str]:
    """The package modules the import statements anywhere in ``tree`` name."""
    found: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                found.add(alias.name)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = _resolve_relative(module, is_package, node.level, node.module)
            else:
                base = node.module or ""
            for alias in node.names:
                sub = f"{base}.{alias.name}"
                found.add(sub if sub in modules else base)
    out = set()
    for name in found:
        # "import radarfly.world.radar" names the module itself; keep the longest known prefix.
        while name and name not in modules:
            name = name.rpartition(".")[0]
        if name and name != module:
            out.add(name)
    return out


def import_graph() -> dict[str, set[str]]:
    files = module_files()
    names = set(files)
    return {m: imports_of(m, p, names) for m, p in files.items()}


def find_cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components with more than one module (Tarjan), each sorted."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    out: list[list[str]] = []
    counter = 0

    def visit(v: str) -> None:
        nonlocal counter
        index[v] = low[v] = counter
        counter += 1
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph.get(v, ())):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def _one_cycle(graph: dict[str, set[str]], comp: list[str]) -> list[str]:
    """A shortest closed walk through the component's first module, for the failure message."""
    members = set(comp)
    start = comp[0]
    prev: dict[str, str] = {}
    frontier = [start]
    seen = {start}
    while frontier:
        nxt = []
        for v in frontier:
            for w in sorted(graph[v] & members):
                if w == start:
                    path = [v]
                    while path[-1] != start:
                        path.append(prev[path[-1]])
                    return [start, *reversed(path[:-1]), start] if len(path) > 1 else [start, v, start]
                if w not in seen:
                    seen.add(w)
                    prev[w] = v
                    nxt.append(w)
        frontier = nxt
    return comp  # pragma: no cover - a component always has a cycle through each member


# --- the checker itself, on hand-made graphs and sources -------------------------------------------------


def test_find_cycles_on_known_graphs() -> None:
    assert find_cycles({"a": {"b"}, "b": {"c"}, "c": set()}) == []
    assert find_cycles({"a": {"b"}, "b": {"a"}, "c": {"a"}}) == [["a", "b"]]
    two = find_cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"e"}, "e": {"d", "a"}})
    assert sorted(two) == [["a", "b", "c"], ["d", "e"]]
    g = {"a": {"b"}, "b": {"c"}, "c": {"a"}}
    assert _one_cycle(g, ["a", "b", "c"]) == ["a", "b", "c", "a"]


def test_imports_of_counts_function_level_and_type_checking_imports(tmp_path: Path) -> None:
    pkg = tmp_path / "radarfly"
    (pkg / "sub").mkdir(parents=True)
    (pkg / "__init__.py").write_text("")
    (pkg / "sub" / "__init__.py").write_text("from .leaf import x\n")
    (pkg / "sub" / "leaf.py").write_text("x = 1\n")
    (pkg / "other.py").write_text("")
    (pkg / "third.py").write_text("")
    (pkg / "main.py").write_text(
        "from typing import TYPE_CHECKING\n"
        "import numpy\n"
        "if TYPE_CHECKING:\n"
        "    from radarfly.other import Thing\n"
        "def f():\n"
        "    import radarfly.third\n"
        "    from radarfly.sub import leaf\n"
        "    from radarfly import sub\n"
    )
    modules = {
        "radarfly",
        "radarfly.sub",
        "radarfly.sub.leaf",
        "radarfly.other",
        "radarfly.third",
        "radarfly.main",
    }
    got = imports_of("radarfly.main", pkg / "main.py", modules)
    assert got == {"radarfly.other", "radarfly.third", "radarfly.sub.leaf", "radarfly.sub"}
    assert imports_of("radarfly.sub", pkg / "sub" / "__init__.py", modules) == {"radarfly.sub.leaf"}


# --- the rules on the package -----------------------------------------------------------------------------


def test_the_graph_covers_the_package() -> None:
    graph = import_graph()
    # a sanity floor: the layers the rules are about are all parsed, with edges
    for name in ("radarfly.scenario", "radarfly.planning.api", "radarfly.world.world", "radarfly.sim"):
        assert name in graph
    assert "radarfly.world.radar" in graph["radarfly.world.world"]
    assert "radarfly.planning.validity" in graph["radarfly.planning.api"]


def test_no_import_cycle_between_radarfly_modules() -> None:
    graph = import_graph()
    cycles = find_cycles(graph)
    shown = [" -> ".join(_one_cycle(graph, comp)) for comp in cycles]
    assert not cycles, "import cycles (each a strongly connected set; one loop shown):\n" + "\n".join(shown)


def module_level_imports_of(module: str, path: Path, modules: set[str]) -> set[str]:
    """The package modules ``module`` imports when it is imported (statements outside any function)."""
    tree = ast.parse(path.read_text(), filename=str(path))
    for node in ast.walk(tree):
        if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
            node.body = []
    return imports_in(tree, module, path.name == "__init__.py", modules)


def test_scenario_imports_the_world_layer_only_inside_functions() -> None:
    # The scenario's world-dependent checks live in scenario/world_checks.py and are called from a function
    # (Scenario.from_dict), so importing radarfly.scenario does not load the world.
    files = module_files()
    inside = [m for m in files if m.split(".")[:2] == ["radarfly", "scenario"]]
    for name in (m for m in inside if m != "radarfly.scenario.world_checks"):
        top = module_level_imports_of(name, files[name], set(files))
        assert not {m for m in top if m.startswith("radarfly.world")}, name
    code = (
        "import sys, radarfly.scenario\n"
        "print(sorted(m for m in sys.modules if m.startswith('radarfly.world')))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


@pytest.mark.parametrize("module", sorted(module_files()))
def test_module_is_at_most_500_lines(module: str) -> None:
    n = len(module_files()[module].read_text().splitlines())
    assert n <= MAX_LINES, f"{module} has {n} lines (limit {MAX_LINES}): split it along its jobs"
