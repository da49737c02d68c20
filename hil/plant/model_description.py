"""The one reader of an FMU's model description, used by the plant, ``check`` and systems.

:func:`fmu_file_problem` says in one line why a path is not a loadable FMU;
:func:`read_model_description` returns fmpy's model description of a loadable one (FMI 2.0 or
3.0) or raises :class:`~hil.errors.ConfigError`; :func:`variables_of` turns it into the
bench's variable table (:class:`VariableInfo` by name).
"""

from __future__ import annotations

import functools
import zipfile
import zlib
from dataclasses import dataclass
from pathlib import Path
from xml.etree import ElementTree

import fmpy

from hil.errors import ConfigError


@dataclass(frozen=True)
class VariableInfo:
    """What the model description says of one variable."""

    name: str
    value_reference: int
    type: str
    causality: str
    variability: str
    unit: str | None
    start: str | None
    description: str | None
    minimum: float | None = None
    maximum: float | None = None
    dimensions: int = 0  # FMI 3 array dimensions (0: a scalar)


def fmi_version_of(path: Path) -> str | None:
    """The ``fmiVersion`` attribute of the archive's modelDescription.xml (None: no such file)."""
    with zipfile.ZipFile(path) as zf:
        try:
            root = ElementTree.fromstring(zf.read("modelDescription.xml"))
        except KeyError:
            return None
    return root.get("fmiVersion")


def _archive_problem(path: Path) -> str | None:
    """Why the zip archive at ``path`` cannot be extracted as fmpy extracts it, or None:
    member names with backslashes (a zip packed on Windows by hand; fmpy refuses them) or a
    damaged member (its CRC does not match)."""
    stat = path.stat()
    return _archive_problem_of(str(path.resolve()), stat.st_size, stat.st_mtime_ns)


@functools.lru_cache(maxsize=32)
def _archive_problem_of(path: str, size: int, mtime_ns: int) -> str | None:  # noqa: ARG001
    try:
        with zipfile.ZipFile(path) as zf:
            names = zf.namelist()
            windows = [n for n in names if "\\" in n]
            if windows:
                return (f"has Windows paths in its archive ({len(windows)} of {len(names)} "
                        f"names use backslashes, e.g. '{windows[0]}'), which fmpy refuses to "
                        "extract; re-export the FMU, or repack it with forward slashes")
            bad = zf.testzip()
    except (zipfile.BadZipFile, zlib.error, EOFError, OSError, ValueError) as exc:
        return (f"is a damaged zip archive ({exc}); copy or export the FMU again")
    if bad is not None:
        return (f"is a damaged zip archive ('{bad}' fails its CRC check); copy or export the "
                "FMU again")
    return None


def fmu_file_problem(path: Path) -> str | None:
    """Why ``path`` is not an FMU the bench runs (FMI 2.0 or 3.0), as a phrase that follows the
    file's name ("does not exist; ..."), or None."""
    if not path.exists():
        return "does not exist; give the path of a .fmu file"
    if path.is_dir():
        return "is a folder; give the path of a .fmu file (an extracted FMU is not run)"
    if not zipfile.is_zipfile(path):
        return "is not an FMU (not a zip archive); give a .fmu file exported by an FMI tool"
    problem = _archive_problem(path)
    if problem:
        return problem
    try:
        version = fmi_version_of(path)
    except ElementTree.ParseError as exc:
        return f"has an unreadable model description: {exc}"
    if version is None:
        return "holds no modelDescription.xml; it is not an FMU"
    if version.startswith("1."):
        return (f"is an FMI {version} FMU; the bench runs FMI 2.0 and 3.0: re-export it as "
                "FMI 2.0 or 3.0")
    if version != "2.0" and not version.startswith("3."):
        return f"has fmiVersion '{version}'; the bench runs FMI 2.0 and 3.0"
    return None


#: The ending of an FMU's shared library by fmpy's platform name (others: ``.so``).
_LIBRARY_SUFFIX = {"darwin64": ".dylib", "win64": ".dll", "win32": ".dll"}


def binary_problem(path: Path, model_description: object, interface: object) -> str | None:
    """Why the FMU at ``path`` has no binary for this machine for ``interface`` (its
    ``coSimulation`` or ``modelExchange``), as a phrase after the file's name, or None."""
    platform = fmpy.platform_tuple if fmi_major(model_description) == 3 else fmpy.platform
    want = (f"binaries/{platform}/{interface.modelIdentifier}"
            f"{_LIBRARY_SUFFIX.get(fmpy.platform, '.so')}")
    with zipfile.ZipFile(path) as zf:
        files = set(zf.namelist())
    if want in files:
        return None
    have = sorted({f.split("/")[1] for f in files if f.startswith("binaries/")
                   and f.count("/") >= 2})
    return (f"has no binary for this platform ({want} is missing; it has "
            f"{', '.join(have) or 'no binaries'}); re-export the FMU for {platform}")


def read_model_description(path: str | Path) -> object:
    """fmpy's model description of the FMU at ``path``; ConfigError (one line) if unreadable.

    Parsed once per version of the file (its path, size and modification time): a run reads
    it about ten times (check, probe, binding, each instance), a sweep worker for every run.
    The object is shared: read it, do not change it."""
    path = Path(path)
    problem = fmu_file_problem(path)
    if problem:
        raise ConfigError(f"'{path}' {problem}")
    stat = path.stat()
    try:
        return _parsed(str(path.resolve()), stat.st_size, stat.st_mtime_ns)
    except Exception as exc:  # fmpy raises bare exceptions for broken descriptions
        raise ConfigError(f"'{path}' has an unreadable model description: {exc}") from exc


@functools.lru_cache(maxsize=32)
def _parsed(path: str, size: int, mtime_ns: int) -> object:  # noqa: ARG001 - the cache key
    return fmpy.read_model_description(path, validate=False)


def fmi_major(model_description: object) -> int:
    """2 or 3, the FMI major version of a model description."""
    return 2 if model_description.fmiVersion == "2.0" else 3


def _bound(v: object, key: str) -> float | None:
    value = getattr(v, key, None)
    declared = getattr(v, "declaredType", None)
    if value is None and declared is not None:
        value = getattr(declared, key, None)
    try:
        return None if value is None else float(value)
    except (TypeError, ValueError):
        return None


def variables_of(model_description: object) -> dict[str, VariableInfo]:
    """The variables of an fmpy model description by name."""
    return {
        v.name: VariableInfo(
            v.name, v.valueReference, v.type, v.causality, v.variability,
            getattr(v, "unit", None) or (v.declaredType.unit if v.declaredType else None),
            v.start, v.description, _bound(v, "min"), _bound(v, "max"),
            len(getattr(v, "dimensions", None) or ()))
        for v in model_description.modelVariables
    }
