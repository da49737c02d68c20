"""The layout's rules, read from the source with ast: no import circles (imports inside
functions included), nothing below the bench imports it, and no project module is imported
inside a function (lazy imports are for heavy third-party libraries only)."""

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


GRAPH, INSIDE_FUNCTIONS = _imports()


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
