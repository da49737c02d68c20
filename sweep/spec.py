"""The sweep file: which runs a sweep makes, read and checked before any run starts.

A sweep file is TOML with these tables::

    [grid]                 # run options, each a list: every combination is one run
    controller = ["passive", "mixed"]
    speed = [10.0, 20.0]
    [fixed]                # run options with one value for every run
    duration = 1.0
    [set]                  # FMU start values: a value, or a list (then part of the grid)
    c_max = [3000.0, 3500.0]
    [law]                  # the control law's options, the same way (--law-option)
    alpha = [5.0, 10.0]

The keys of ``[grid]`` and ``[fixed]`` are the options of one offline run, spelt as in the
sweep file (``road_class`` for ``--road-class``, ``map`` for ``--map``): the caller passes
them as :class:`RunOption` (the CLI reads them from ``hil-run``'s own parser). Relative paths
are relative to the sweep file's folder. Every problem is a one-line
:class:`~sweep.errors.SweepFileError` that names the table and the key.
"""

from __future__ import annotations

import difflib
import itertools
import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

from hil.plant.mapping import read_toml
from sweep.errors import SweepFileError

#: The tables of name = value pairs a run passes on, and what they hold; a list is a grid axis.
NAMED_TABLES = {"set": "FMU start values", "law": "control-law options"}
TABLES = ("grid", "fixed", *NAMED_TABLES)
#: A grid larger than this is refused before it is expanded.
MAX_RUNS = 100_000
KINDS = ("float", "int", "str", "path")


@dataclass(frozen=True)
class RunOption:
    """One option of an offline run: its key in the sweep file, its command-line flag, the
    kind of its value (one of :data:`KINDS`) and its choices (None: any value)."""

    key: str
    flag: str
    kind: str
    choices: tuple | None = None


@dataclass(frozen=True)
class RunPoint:
    """One run of the sweep: every option given (grid and fixed), the name = value pairs of
    each of :data:`NAMED_TABLES` (``named["set"]``: FMU start values, ``named["law"]``: the
    law's options), and the values of the grid's axes (the columns of its row)."""

    options: dict
    named: dict
    axes: dict


@dataclass(frozen=True)
class SweepSpec:
    """A checked sweep file: grid axes and fixed values, of run options and of each named
    table (table -> name -> list, table -> name -> value)."""

    path: Path
    grid: dict
    fixed: dict
    named_grid: dict
    named_fixed: dict

    @property
    def axis_values(self) -> dict[str, list]:
        """Each grid axis and its values, run options first, in file order."""
        out = dict(self.grid)
        for table in NAMED_TABLES:
            out.update(self.named_grid[table])
        return out

    @property
    def axes(self) -> list[str]:
        """The names of the grid's axes, run options first, in file order."""
        return list(self.axis_values)

    @property
    def size(self) -> int:
        """How many runs the grid makes."""
        return math.prod(len(v) for v in self.axis_values.values())

    def points(self) -> list[RunPoint]:
        """Every combination of the grid, the last axis varying fastest."""
        values = self.axis_values
        out = []
        for combo in itertools.product(*values.values()):
            axes = dict(zip(values, combo, strict=True))
            options = {**self.fixed, **{k: axes[k] for k in self.grid}}
            named = {t: {**self.named_fixed[t], **{k: axes[k] for k in self.named_grid[t]}}
                     for t in NAMED_TABLES}
            out.append(RunPoint(options, named, axes))
        return out


def _fail(path: Path, where: str, message: str) -> SweepFileError:
    return SweepFileError(f"{path}: {where}: {message}")


def _option_value(path: Path, where: str, option: RunOption, value: object) -> object:
    """``value`` checked against the option's kind and choices (paths made absolute)."""
    kind = option.kind
    if isinstance(value, bool | dict | list):
        ok = False
    elif kind == "float":
        ok = isinstance(value, int | float)
        value = float(value) if ok else value
    elif kind == "int":
        ok = isinstance(value, int)
    else:
        ok = isinstance(value, str)
    if not ok:
        want = {"float": "a number", "int": "an integer", "str": "a string",
                "path": "a path (a string)"}[kind]
        raise _fail(path, where, f"must be {want} (got {value!r})")
    if kind == "float" and not math.isfinite(value):
        raise _fail(path, where, f"must be a finite number (got {value!r})")
    if option.choices is not None and value not in option.choices:
        raise _fail(path, where, f"{value!r} is not one of "
                                 f"{', '.join(str(c) for c in option.choices)}")
    if kind == "path":
        value = str(Path(value) if Path(value).is_absolute() else (path.parent / value).absolute())
    return value


def _named_value(path: Path, where: str, value: object) -> object:
    if isinstance(value, bool | int | str) or (isinstance(value, float) and math.isfinite(value)):
        return value
    raise _fail(path, where, f"a value is a number, a boolean or a string (got {value!r})")


def _listed(path: Path, where: str, values: object) -> list:
    if not isinstance(values, list):
        raise _fail(path, where, f"a grid axis is a list of values (got {values!r}); put a "
                                 "single value in [fixed]")
    if not values:
        raise _fail(path, where, "empty list; give at least one value")
    return values


def _no_repeats(path: Path, where: str, values: list) -> list:
    seen = set()
    for v in values:
        if (type(v), v) in seen:
            raise _fail(path, where, f"{v!r} appears twice")
        seen.add((type(v), v))
    return values


def _option(path: Path, table: str, key: str, options: Mapping[str, RunOption]) -> RunOption:
    if key in options:
        return options[key]
    close = difflib.get_close_matches(key, list(options), n=1)
    hint = f"; did you mean {close[0]}?" if close else ""
    raise _fail(path, f"[{table}] {key}", f"not an option of an offline run{hint} (options: "
                                          f"{', '.join(options)})")


def _run_options(path: Path, data: dict, options: Mapping[str, RunOption]) -> tuple[dict, dict]:
    grid: dict = {}
    fixed: dict = {}
    for table, out in (("grid", grid), ("fixed", fixed)):
        section = data.get(table, {})
        if not isinstance(section, dict):
            raise _fail(path, f"[{table}]", "must be a table")
        for key, raw in section.items():
            option = _option(path, table, key, options)
            where = f"[{table}] {key}"
            if table == "grid":
                out[key] = _no_repeats(path, where, [_option_value(path, where, option, v)
                                                     for v in _listed(path, where, raw)])
            else:
                out[key] = _option_value(path, where, option, raw)
    both = sorted(set(grid) & set(fixed))
    if both:
        raise _fail(path, f"[grid] {both[0]}", "also given in [fixed]; give it in one table")
    return grid, fixed


def _named_values(path: Path, data: dict, table: str,
                  taken: set[str]) -> tuple[dict, dict]:
    """One named table's grid axes and fixed values; ``taken``: names used elsewhere."""
    section = data.get(table, {})
    if not isinstance(section, dict):
        raise _fail(path, f"[{table}]", f"must be a table of {NAMED_TABLES[table]}")
    grid, fixed = {}, {}
    for name, raw in section.items():
        where = f"[{table}] {name}"
        if name in taken:
            raise _fail(path, where, "the name is also a run option or in another table; "
                                     "a grid axis has one name")
        if isinstance(raw, list):
            grid[name] = _no_repeats(path, where, [_named_value(path, where, v)
                                                   for v in _listed(path, where, raw)])
        else:
            fixed[name] = _named_value(path, where, raw)
        taken.add(name)
    return grid, fixed


def read_sweep(path: str | Path, options: Mapping[str, RunOption]) -> SweepSpec:
    """Read and check the sweep file at ``path`` against the run ``options`` (by key)."""
    path = Path(path)
    data = read_toml(path, "sweep file")
    unknown = [t for t in data if t not in TABLES]
    if unknown:
        raise _fail(path, f"[{unknown[0]}]", f"unknown table; the tables are "
                                             f"{', '.join(f'[{t}]' for t in TABLES)}")
    grid, fixed = _run_options(path, data, options)
    taken = set(options)
    named = {t: _named_values(path, data, t, taken) for t in NAMED_TABLES}
    spec = SweepSpec(path, grid, fixed, {t: v[0] for t, v in named.items()},
                     {t: v[1] for t, v in named.items()})
    if spec.size > MAX_RUNS:
        raise _fail(path, "[grid]", f"{spec.size:,} runs is more than {MAX_RUNS:,}; split the "
                                    "sweep")
    return spec
