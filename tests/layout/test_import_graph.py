"""The layout's rules, read from the source with ast: no import circles between modules
(imports inside functions included) nor between packages (issue 28: the known ones are listed
and xfail strictly), nothing below the bench imports it, and no project module is imported
inside a function (lazy imports are for heavy third-party libraries only).

The one declared lazy import of the project's own modules is ``hil-run``'s command registry:
each ``Command(NAME, "module.name", HELP)`` in ``hil/cli/__init__.py`` is loaded by
``importlib.import_module`` only when that command runs. The walk reads the table and counts
each entry as an import of ``hil.cli``, so the rules below see those edges; any other
``importlib.import_module`` or ``__import__`` in the project fails."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
PACKAGES = ("hil", "paper", "mr_rig", "sweep", "ecu", "can_protocol", "plant_fmu",
            "rt_process", "native_lib")
#: Packages below the bench: they never import it (nor what sits beside it).
BELOW_THE_BENCH = ("ecu", "can_protocol", "plant_fmu", "rt_process", "native_lib")
BENCH_AND_BESIDE = ("hil", "paper", "mr_rig", "sweep")


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _modules() -> dict[str, Path]:
    out = {}
    for pkg in PACKAGES:
        for path in sorted((ROOT / pkg).rglob("*.py")):
            out[_module_name(path)] = path
    return out


MODULES = _modules()


def _resolve(node: ast.ImportFrom, here: str, is_package: bool) -> str:
    if not node.level:
        return node.module or ""
    base = here.split(".")
    base = base if is_package else base[:-1]
    base = base[: len(base) - (node.level - 1)]
    return ".".join(base + ([node.module] if node.module else []))


def _targets(node: ast.AST, here: str, is_package: bool) -> list[str]:
    """The project modules an import statement loads."""
    if isinstance(node, ast.Import):
        names = [a.name for a in node.names]
    else:
        mod = _resolve(node, here, is_package)
        subs = [f"{mod}.{a.name}" for a in node.names if f"{mod}.{a.name}" in MODULES]
        names = subs if len(subs) == len(node.names) else [mod, *subs]
    out = []
    for name in names:
        while name and name not in MODULES:  # "a.b.func" -> the module "a.b"
            name = name.rpartition(".")[0]
        if name and name != here:
            out.append(name)
    return out


def _imports() -> tuple[dict[str, set[str]], list[str]]:
    """Edges module -> imported modules, and the project imports found inside functions."""
    graph: dict[str, set[str]] = {m: set() for m in MODULES}
    inside: list[str] = []
    for mod, path in MODULES.items():
        tree = ast.parse(path.read_text(encoding="utf-8"), str(path))
        is_package = path.name == "__init__.py"
        for fn in [n for n in ast.walk(tree)
                   if isinstance(n, ast.FunctionDef | ast.AsyncFunctionDef)]:
            for node in ast.walk(fn):
                if isinstance(node, ast.Import | ast.ImportFrom):
                    for target in _targets(node, mod, is_package):
                        inside.append(f"{path.relative_to(ROOT)}:{node.lineno} imports "
                                      f"{target} inside {fn.name}()")
        for node in ast.walk(tree):
            if isinstance(node, ast.Import | ast.ImportFrom):
                graph[mod].update(_targets(node, mod, is_package))
    return graph, inside


#: The declared lazy imports: module -> the name of the registry constructor whose second
#: argument names a module it loads by importlib (``Command(name, module, help)``).
LAZY_REGISTRIES = {"hil.cli": "Command"}
#: Where importlib may import by name: the registry's own loader.
LAZY_LOADERS = {("hil.cli", "load")}


def _registry_entries(mod: str, tree: ast.AST) -> set[str]:
    """The modules the registry table of ``mod`` names (the lazy imports it declares)."""
    ctor = LAZY_REGISTRIES.get(mod)
    return {node.args[1].value for node in ast.walk(tree)
            if ctor and isinstance(node, ast.Call) and isinstance(node.func, ast.Name)
            and node.func.id == ctor and len(node.args) >= 2
            and isinstance(node.args[1], ast.Constant) and isinstance(node.args[1].value, str)}


def _dynamic_imports(mod: str, path: Path, tree: ast.AST) -> list[str]:
    """``importlib.import_module`` / ``__import__`` calls outside the declared loaders."""
    out = []
    for fn in [n for n in ast.walk(tree) if isinstance(n, ast.FunctionDef | ast.AsyncFunctionDef)]:
        if (mod, fn.name) in LAZY_LOADERS:
            continue
        for node in ast.walk(fn):
            if isinstance(node, ast.Call) and ast.unparse(node.func) in (
                    "importlib.import_module", "import_module", "__import__"):
                out.append(f"{path.relative_to(ROOT)}:{node.lineno} {ast.unparse(node)} "
                           f"in {fn.name}()")
    return out


def _lazy_edges() -> tuple[dict[str, set[str]], list[str]]:
    """Edges of the declared registries, and the dynamic imports found elsewhere."""
    edges: dict[str, set[str]] = {}
    dynamic: list[str] = []
    for mod, path in MODULES.items():
        tree = ast.parse(path.read_text(encoding="utf-8"), str(path))
        edges[mod] = _registry_entries(mod, tree)
        dynamic += _dynamic_imports(mod, path, tree)
    return edges, dynamic


GRAPH, INSIDE_FUNCTIONS = _imports()
LAZY_EDGES, DYNAMIC_IMPORTS = _lazy_edges()
for _mod, _targets_of in LAZY_EDGES.items():
    GRAPH[_mod].update(_targets_of)


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components of more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in graph[v]:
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
                found.append(sorted(comp))

    for v in graph:
        if v not in index:
            visit(v)
    return found


def test_the_walk_sees_the_project():
    assert {"hil.run", "hil.loop.tick", "ecu.core", "can_protocol.codec",
            "plant_fmu.build", "paper.report", "mr_rig.characterize"} <= set(MODULES)
    assert "hil.loop.tick" in GRAPH["hil.run"] or "hil.loop.offline" in GRAPH["hil.run"]


def test_the_cycle_finder_finds_a_circle():
    assert _cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]


def test_no_import_circles():
    assert _cycles(GRAPH) == []


@pytest.mark.parametrize("package", BELOW_THE_BENCH)
def test_nothing_below_the_bench_imports_it(package):
    bad = [f"{m} -> {t}" for m, targets in GRAPH.items() if m.split(".")[0] == package
           for t in targets if t.split(".")[0] in BENCH_AND_BESIDE]
    assert bad == []


def test_the_bench_imports_what_stands_beside_it_only_in_its_command_line():
    bad = [f"{m} -> {t}" for m, targets in GRAPH.items()
           if m.split(".")[0] == "hil" and not m.startswith("hil.cli")
           for t in targets if t.split(".")[0] in ("paper", "mr_rig", "sweep")]
    assert bad == []


def test_no_project_module_is_imported_inside_a_function():
    assert INSIDE_FUNCTIONS == []


def test_the_sweep_stands_beside_the_bench_and_only_its_command_imports_it():
    into = sorted(m for m, targets in GRAPH.items() if m.split(".")[0] == "hil"
                  for t in targets if t.split(".")[0] == "sweep")
    assert set(into) == {"hil.cli.sweep"}
    assert [f"{m} -> {t}" for m, targets in GRAPH.items() if m.split(".")[0] == "sweep"
            for t in targets if t.startswith("hil.cli")] == []


def test_the_command_registry_is_read_as_imports_and_names_real_modules():
    assert LAZY_EDGES["hil.cli"] >= {"hil.cli.check", "hil.cli.sweep", "hil.cli.bench"}
    assert LAZY_EDGES["hil.cli"] <= set(MODULES)
    assert LAZY_EDGES["hil.cli"] <= GRAPH["hil.cli"]


def test_modules_are_imported_by_name_only_through_the_command_registry():
    assert DYNAMIC_IMPORTS == []


def _package_graph(graph: dict[str, set[str]], package: str) -> dict[str, set[str]]:
    """The import graph between the parts of ``package`` ("" for the project's top
    packages): each module counted in the part right below ``package`` that holds it (a
    subpackage, a module, or ``__init__`` for the package's own ``__init__.py``)."""
    prefix = f"{package}." if package else ""

    def part(mod: str) -> str | None:
        if mod == package:
            return "__init__"
        if not mod.startswith(prefix):
            return None
        return mod[len(prefix):].split(".")[0]

    out: dict[str, set[str]] = {}
    for mod, targets in graph.items():
        here = part(mod)
        if here is None:
            continue
        out.setdefault(here, set())
        for target in targets:
            there = part(target)
            if there is not None and there != here:
                out[here].add(there)
                out.setdefault(there, set())
    return out


def _packages(graph: dict[str, set[str]]) -> list[str]:
    """The packages of ``graph``'s modules, "" (the top, whose parts are the top packages)
    first."""
    return ["", *sorted({m.rsplit(".", k)[0] for m in graph for k in range(1, m.count(".") + 1)})]


def package_cycles(graph: dict[str, set[str]]) -> dict[tuple[str, tuple[str, ...]], str]:
    """Every circle between the parts of a package: (package, its parts in the circle) ->
    the imports that make it, ``a.b -> c.d``."""
    found = {}
    for package in _packages(graph):
        for comp in _cycles(_package_graph(graph, package)):
            prefix = f"{package}." if package else ""
            inside = {f"{prefix}{p}" if p != "__init__" else package for p in comp}
            edges = sorted(f"{m} -> {t}" for m, targets in graph.items() for t in targets
                           if _part_of(m, inside) and _part_of(t, inside)
                           and _part_of(m, inside) != _part_of(t, inside))
            found[(package, tuple(comp))] = "; ".join(edges)
    return found


def _part_of(mod: str, parts: set[str]) -> str | None:
    return next((p for p in parts if mod == p or mod.startswith(f"{p}.")), None)


PACKAGE_CYCLES = package_cycles(GRAPH)
#: The package-level circles issue 28 found, each to be broken there (the test of each xfails
#: strictly: once it is gone, take it from this table).
KNOWN_PACKAGE_CYCLES = {
    ("", ("hil", "mr_rig", "paper", "sweep")):
        "issue 28: hil/cli imports paper, sweep and mr_rig, which import hil",
    ("hil", ("ecu_link", "loop", "record")):
        "issue 28: ecu_link, loop and record form one knot (config has left it)",
}


def test_the_package_cycle_finder_lifts_module_imports_to_their_parts():
    graph = {"p.a.x": {"p.b.y"}, "p.b.y": {"p.a.z"}, "p.a.z": set(), "q": {"p.a.x"}}
    assert _package_graph(graph, "p") == {"a": {"b"}, "b": {"a"}}
    assert package_cycles(graph) == {("p", ("a", "b")): "p.a.x -> p.b.y; p.b.y -> p.a.z"}


def test_no_package_cycles_but_the_known_ones():
    """A circle between packages not in KNOWN_PACKAGE_CYCLES (a new one, or a known one that
    grew) fails here with the imports that make it."""
    new = {f"{pkg or '(top)'}: {' <-> '.join(parts)}": edges
           for (pkg, parts), edges in PACKAGE_CYCLES.items()
           if (pkg, parts) not in KNOWN_PACKAGE_CYCLES}
    assert new == {}


@pytest.mark.parametrize("known", [
    pytest.param(key, id=f"{key[0] or 'top'}:{'-'.join(key[1])}",
                 marks=pytest.mark.xfail(strict=True, reason=reason))
    for key, reason in KNOWN_PACKAGE_CYCLES.items()])
def test_a_known_package_cycle_is_broken(known):
    assert known not in PACKAGE_CYCLES, PACKAGE_CYCLES.get(known)
