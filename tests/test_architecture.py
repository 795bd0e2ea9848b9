"""Architecture rules of the package: an acyclic import graph, a layer order, cohesive classes and modules.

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

#: The largest module the project allows, in lines: one job may take about 800; above this it holds two.
MAX_LINES = 900

#: The layers of the package, bottom up: a module may import its own layer and the layers below, never one
#: above. A name is a package or a module; a module belongs to the longest name that prefixes it. The root
#: package ``radarfly`` (its ``__init__``: the public API, which loads the upper layers lazily) sits with the
#: pipeline. The scenario sits above the world and the controllers: it validates its ``[controller]`` table
#: with the controllers' registered schemas and checks its start and goal on its world; the world and the
#: controllers read the scenario's tables as plain configuration and never import it.
LAYERS: tuple[tuple[str, ...], ...] = (
    ("radarfly.errors", "radarfly.interfaces", "radarfly.vehicle", "radarfly.runtime"),
    ("radarfly.world",),
    ("radarfly.control",),
    ("radarfly.scenario",),
    ("radarfly.planning",),
    ("radarfly.sim",),
    ("radarfly.pipeline", "radarfly"),
    ("radarfly.campaign", "radarfly.experiments", "radarfly.tuning", "radarfly.export", "radarfly.envs"),
    ("radarfly.report",),
    ("radarfly.serve",),
    ("radarfly.commands",),
)

#: Packages that never import each other in either direction (both speak through ``radarfly.interfaces``).
INDEPENDENT: tuple[tuple[str, str], ...] = (("radarfly.planning", "radarfly.control"),)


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


def layer_of(module: str, layers: tuple[tuple[str, ...], ...]) -> tuple[int, str]:
    """The index of ``module``'s layer and the layer name that holds it (the longest prefix)."""
    best: tuple[int, str] | None = None
    for i, names in enumerate(layers):
        for name in names:
            inside = module == name or module.startswith(name + ".")
            if inside and (best is None or len(name) > len(best[1])):
                best = (i, name)
    if best is None:
        raise KeyError(f"{module} is in no layer of LAYERS: add its package to the layer of its job")
    return best


def layer_violations(
    graph: dict[str, set[str]],
    layers: tuple[tuple[str, ...], ...],
    independent: tuple[tuple[str, str], ...] = (),
) -> list[str]:
    """Every import of a higher layer, and every import between two independent packages, as text."""
    out = []
    for module in sorted(graph):
        i, name = layer_of(module, layers)
        for dep in sorted(graph[module]):
            j, dep_name = layer_of(dep, layers)
            if j > i:
                out.append(f"{module} (layer {i}, {name}) imports {dep} (layer {j}, {dep_name})")
            for a, b in independent:
                if {name, dep_name} == {a, b}:
                    out.append(f"{module} imports {dep}: {a} and {b} are independent")
    return out


def split_classes(sources: dict[str, str]) -> list[str]:
    """Classes split across modules: a base with exactly one subclass, in another module of its package.

    ``sources`` maps dotted module names to their source. A base class counts when it is defined in the
    package, has exactly one subclass, that subclass lives in another module of the same package, and the
    base is never instantiated by a call of its own name: then the two are one class cut in two files (one
    job belongs in one class, and a helper the class owns is composition, not a base class).
    """
    classes: dict[tuple[str, str], list[tuple[str, str]]] = {}
    called: set[str] = set()
    for module, text in sources.items():
        tree = ast.parse(text)
        imported: dict[str, tuple[str, str]] = {}
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom) and node.module and not node.level:
                for alias in node.names:
                    imported[alias.asname or alias.name] = (node.module, alias.name)
            elif isinstance(node, ast.Call):
                f = node.func
                if isinstance(f, ast.Name | ast.Attribute):
                    called.add(f.id if isinstance(f, ast.Name) else f.attr)
        local = {n.name for n in tree.body if isinstance(n, ast.ClassDef)}
        for node in tree.body:
            if isinstance(node, ast.ClassDef):
                bases = [b.id for b in node.bases if isinstance(b, ast.Name)]
                classes[(module, node.name)] = [
                    (module, b) if b in local else imported[b] for b in bases if b in local or b in imported
                ]
    subclasses: dict[tuple[str, str], list[tuple[str, str]]] = {}
    for cls, bases in classes.items():
        for base in bases:
            if base in classes:
                subclasses.setdefault(base, []).append(cls)
    out = []
    for (module, name), subs in sorted(subclasses.items()):
        if len(subs) != 1 or name in called:
            continue
        sub_module, sub_name = subs[0]
        if sub_module != module and sub_module.rpartition(".")[0] == module.rpartition(".")[0]:
            out.append(f"{sub_module}.{sub_name} extends {module}.{name}, its only subclass")
    return out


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


def test_layer_violations_on_a_hand_made_graph() -> None:
    layers = (("p.low",), ("p.mid", "p.side"), ("p.top", "p"))
    ok = {"p.low.a": set(), "p.mid": {"p.low.a"}, "p.side.x": {"p.mid"}, "p.top.b": {"p.side.x", "p.low.a"}}
    assert layer_violations(ok, layers) == []
    bad = {**ok, "p.low.b": {"p.top.b"}, "p.mid": {"p.low.a", "p"}}
    assert layer_violations(bad, layers) == [
        "p.low.b (layer 0, p.low) imports p.top.b (layer 2, p.top)",
        "p.mid (layer 1, p.mid) imports p (layer 2, p)",
    ]
    # independent packages of one layer may not import each other, in either direction
    assert layer_violations(ok, layers, (("p.mid", "p.side"),)) == [
        "p.side.x imports p.mid: p.mid and p.side are independent"
    ]
    with pytest.raises(KeyError, match="p.elsewhere"):
        layer_violations({"p.elsewhere": set()}, (("p.low",),))


def test_split_classes_finds_a_class_cut_in_two_files() -> None:
    sources = {
        "p.k.base": "class Half:\n    pass\nclass Used:\n    pass\nclass Shared:\n    pass\n",
        "p.k.whole": (
            "from p.k.base import Half, Used, Shared\n"
            "class Whole(Half):\n    pass\n"
            "class Special(Used):\n    pass\n"
            "class One(Shared):\n    pass\n"
            "class Two(Shared):\n    pass\n"
            "x = Used()\n"
        ),
        "p.other.mod": "from p.k.base import Half\n",
    }
    # Half: one subclass in another module of its package, never built itself -> split
    # Used: built on its own (a real base); Shared: two subclasses
    assert split_classes(sources) == ["p.k.whole.Whole extends p.k.base.Half, its only subclass"]
    one_file = {"p.k.base": "class Half:\n    pass\nclass Whole(Half):\n    pass\n"}
    assert split_classes(one_file) == []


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


def test_no_lower_layer_imports_a_higher_one() -> None:
    found = layer_violations(import_graph(), LAYERS, INDEPENDENT)
    assert not found, "imports against the layer order (LAYERS):\n" + "\n".join(found)


def test_every_layer_name_exists() -> None:
    names = set(module_files())
    missing = [n for layer in LAYERS for n in layer if n not in names]
    assert not missing, f"LAYERS names what is not a module or package: {missing}"


def test_the_package_root_holds_only_the_api_errors_interfaces_and_pipeline() -> None:
    root = sorted(p.name for p in (SRC / PACKAGE).glob("*.py"))
    assert root == ["__init__.py", "errors.py", "interfaces.py", "pipeline.py"]


def test_no_class_is_split_across_modules() -> None:
    files = module_files()
    found = split_classes({m: p.read_text() for m, p in files.items()})
    assert not found, "classes split across files (join them, or own the helper):\n" + "\n".join(found)


@pytest.mark.parametrize("module", sorted(module_files()))
def test_module_is_at_most_900_lines(module: str) -> None:
    n = len(module_files()[module].read_text().splitlines())
    assert n <= MAX_LINES, f"{module} has {n} lines (limit {MAX_LINES}): it holds more than one job"
