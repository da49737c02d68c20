"""docs/architecture.md's table of folders and what each may import, checked against the
code: every import of a project module is one its folder's row allows (or inside the folder),
every name a row allows is imported by some module of that folder, and every folder of the
project has a row. The table cannot drift from the code without this test failing.

How a row's "may import" cell reads: each name in backticks is a package or module (`hil`,
`hil.errors`) whose modules may be imported; words in parentheses are comments; "everything
in `hil/`" allows all of ``hil``; "nothing of ours" allows no project module; names that are
not the project's (`dask`) are third-party and not checked here. The row "`hil/` top" is the
modules directly in ``hil/`` (``config``, ``run``, ...)."""

from __future__ import annotations

import re
from pathlib import Path

import pytest
from test_import_graph import GRAPH, MODULES, PACKAGES, ROOT

DOC = ROOT / "docs" / "architecture.md"
#: The row of the bench's own top-level modules.
TOP = "hil"


def _allowed(cell: str) -> tuple[tuple[str, ...], bool]:
    """The project names a "may import" cell allows, and whether each must be used (not
    for "everything in ...")."""
    cell = re.sub(r"\([^)]*\)", "", cell)
    names = tuple(n.rstrip("/").replace("/", ".") for n in re.findall(r"`([^`]+)`", cell)
                  if n.rstrip("/").split("/")[0].split(".")[0] in PACKAGES)
    return names, "everything in" not in cell


def read_table(text: str) -> dict[str, tuple[tuple[str, ...], bool]]:
    """Folder (as a module prefix, ``hil.loop``; ``hil`` for "`hil/` top") -> what it may
    import, from the markdown table whose header is ``| folder | owns | may import |``."""
    lines = text.splitlines()
    start = next(i for i, line in enumerate(lines)
                 if re.match(r"\|\s*folder\s*\|.*\|\s*may import\s*\|", line))
    table = {}
    for line in lines[start + 2:]:
        if not line.startswith("|"):
            break
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        folder = re.fullmatch(r"`([^`]+)/`( top)?", cells[0])
        assert folder, f"docs/architecture.md: a row's folder is not `folder/`: {cells[0]}"
        table[folder.group(1).replace("/", ".")] = _allowed(cells[-1])
    return table


TABLE = read_table(DOC.read_text(encoding="utf-8"))


def row_of(mod: str) -> str | None:
    """The table's row of module ``mod``: its innermost folder with a row (``hil``'s own
    modules are the "`hil/` top" row)."""
    if mod == TOP or (mod.count(".") == 1 and mod.startswith(f"{TOP}.")
                      and MODULES[mod].name != "__init__.py"):
        return TOP
    return max((f for f in TABLE if f != TOP and (mod == f or mod.startswith(f"{f}."))),
               key=len, default=None)


def _within(mod: str, prefix: str) -> bool:
    return mod == prefix or mod.startswith(f"{prefix}.")


def test_the_table_is_read():
    assert TABLE["can_protocol"] == ((), True)
    assert TABLE["hil.record"][0][:2] == ("hil.errors", "hil.config")
    assert TABLE[TOP][0][0] == "hil" and TABLE[TOP][1] is False
    assert row_of("hil.config") == TOP and row_of("hil.loop.tick") == "hil.loop"
    assert row_of("hil.cli.run") == "hil.cli" and row_of("hil") == TOP


def test_every_module_has_a_row():
    assert sorted(m for m in MODULES if row_of(m) is None) == []


def test_every_import_is_one_the_table_allows():
    bad = []
    for mod, targets in sorted(GRAPH.items()):
        row = row_of(mod)
        names, _ = TABLE[row]
        own = row if row != TOP else f"{TOP}.__top__"  # the top row: its names say it all
        bad += [f"{mod} -> {t} (row {row}/)" for t in sorted(targets)
                if not _within(t, own) and not any(_within(t, n) for n in names)]
    assert bad == [], "imports docs/architecture.md does not allow:\n" + "\n".join(bad)


@pytest.mark.parametrize("row", sorted(r for r, (_, used) in TABLE.items() if used))
def test_every_name_a_row_allows_is_imported(row):
    names, _ = TABLE[row]
    imported = {t for m, targets in GRAPH.items() if row_of(m) == row for t in targets}
    unused = [n for n in names if not any(_within(t, n) for t in imported)]
    assert unused == [], f"docs/architecture.md allows {row}/ imports it does not make"


def test_the_reader_refuses_what_the_code_does_not_do(tmp_path: Path):
    text = ("| folder | owns | may import |\n|---|---|---|\n"
            "| `a/` | x | `hil.errors` (why), `dask`, nothing else |\n"
            "| `hil/` top | y | everything in `hil/` |\n")
    assert read_table(text) == {"a": (("hil.errors",), True), "hil": (("hil",), False)}
