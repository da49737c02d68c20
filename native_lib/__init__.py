"""Compile the project's C helpers (not the plant FMUs) into cached shared libraries.

Shared by the ECU (its compiled core, :mod:`ecu.compiled`) and the bench (its compiled
offline loop, :mod:`hil.loop.compiled`), which import nothing else of each other. A library
is compiled once from its sources into
``$SUSPENSION_HIL_NATIVE_DIR/<name>-<hash>.so`` (default
``${XDG_CACHE_HOME:-~/.cache}/suspension-hil/native/``), ``<hash>`` covering every source,
header and flag, so a changed source gives a fresh build; it is compiled to a temporary
file and renamed into place, so concurrent builds are safe. Nothing is written beside the
sources.

The flags keep IEEE double arithmetic as Python does it (no fused multiply-add, no fast
math), so that compiled code can match the Python reference bit for bit.
"""

from __future__ import annotations

import ctypes
import hashlib
import os
import shutil
import subprocess
import tempfile
from collections.abc import Mapping, Sequence
from pathlib import Path
from types import MappingProxyType

__all__ = ["CFLAGS", "INCLUDE_DIR", "NativeBuildError", "NativeLayoutError", "check_layout",
           "find_compiler", "library_path", "load_library", "read_layout"]

CFLAGS = ("-std=c99", "-O2", "-ffp-contract=off", "-fno-fast-math", "-Wall", "-Wextra",
          "-Werror", "-fPIC", "-shared")


class NativeBuildError(Exception):
    """No C compiler, an unwritable cache, or sources the compiler rejected (one line)."""


class NativeLayoutError(RuntimeError):
    """A ctypes structure that is not the C struct it stands for (a programming error: the C
    and the Python side were changed apart)."""


def find_compiler() -> str | None:
    """The C compiler: ``$CC``, else ``cc``, ``gcc`` or ``clang`` on the PATH; None if none."""
    for cand in (os.environ.get("CC"), "cc", "gcc", "clang"):
        if cand and shutil.which(cand.split()[0]):
            return cand
    return None


def cache_root() -> Path:
    """Directory of the compiled helpers."""
    root = os.environ.get("SUSPENSION_HIL_NATIVE_DIR")
    if root:
        return Path(root).expanduser()
    xdg = os.environ.get("XDG_CACHE_HOME") or str(Path("~/.cache").expanduser())
    return Path(xdg) / "suspension-hil" / "native"


#: This directory: its ``layout.h`` (the layout table each helper exports) is on every
#: helper's include path.
INCLUDE_DIR = Path(__file__).resolve().parent


def library_path(name: str, sources: Sequence[Path], include_dirs: Sequence[Path]) -> Path:
    """Where library ``name`` built from ``sources`` lives in the cache (built or not)."""
    include_dirs = (*include_dirs, INCLUDE_DIR)
    h = hashlib.sha256()
    for flag in CFLAGS:
        h.update(flag.encode() + b"\0")
    headers = sorted(p for d in include_dirs for p in Path(d).glob("*.h"))
    for path in [*sources, *headers]:
        h.update(Path(path).name.encode() + b"\0" + Path(path).read_bytes())
    return cache_root() / f"{name}-{h.hexdigest()[:16]}.so"


def _compile(dest: Path, sources: Sequence[Path], include_dirs: Sequence[Path]) -> None:
    cc = find_compiler()
    if cc is None:
        raise NativeBuildError("no C compiler found: install gcc (e.g. apt-get install gcc) "
                               "or set CC")
    try:
        dest.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise NativeBuildError(f"cannot create {dest.parent} ({exc.strerror}); set "
                               "SUSPENSION_HIL_NATIVE_DIR to a writable directory") from exc
    fd, tmp = tempfile.mkstemp(prefix=f".{dest.stem}-", suffix=".so", dir=dest.parent)
    os.close(fd)
    cmd = [*cc.split(), *CFLAGS, *[f"-I{d}" for d in (*include_dirs, INCLUDE_DIR)], "-o", tmp,
           *[str(s) for s in sources], "-lm"]
    proc = subprocess.run(cmd, capture_output=True, text=True)
    if proc.returncode != 0:
        Path(tmp).unlink(missing_ok=True)
        first = (proc.stderr.strip().splitlines() or ["no output"])[0]
        raise NativeBuildError(f"compiling {dest.stem} failed: {first}")
    os.replace(tmp, dest)


def load_library(name: str, sources: Sequence[Path],
                 include_dirs: Sequence[Path] = ()) -> ctypes.CDLL:
    """The shared library ``name`` compiled from ``sources`` (built first if it is not in
    the cache); raises :class:`NativeBuildError`."""
    path = library_path(name, sources, include_dirs)
    if not path.is_file():
        _compile(path, sources, include_dirs)
    try:
        return ctypes.CDLL(str(path))
    except OSError as exc:
        raise NativeBuildError(f"cannot load {path}: {exc}") from exc


def read_layout(lib: ctypes.CDLL, function: str) -> dict[str, int]:
    """The layout table a library exports through ``function`` (``const char *f(int64_t i,
    int64_t *value)``, NULL past the end): ``"sizeof T"`` -> bytes, ``"T.field"`` -> offset
    [bytes], an enum's name -> its value."""
    entry = getattr(lib, function)
    entry.argtypes = [ctypes.c_int64, ctypes.POINTER(ctypes.c_int64)]
    entry.restype = ctypes.c_char_p
    table, value = {}, ctypes.c_int64()
    while (name := entry(len(table), ctypes.byref(value))) is not None:
        table[name.decode()] = value.value
    return table


def check_layout(table: Mapping[str, int], structs: Mapping[str, type[ctypes.Structure]],
                 constants: Mapping[str, int] = MappingProxyType({})) -> None:
    """Raise :class:`NativeLayoutError` unless every ctypes structure in ``structs`` (C name
    -> class) has the size and exactly the fields at the offsets of ``table``
    (:func:`read_layout`), and every one of ``constants`` (the numbers the Python side sizes
    its arrays with) is the C value; a plain exception, so ``python -O`` keeps the check."""
    wrong = []
    for c_name, cls in structs.items():
        if table.get(f"sizeof {c_name}") != ctypes.sizeof(cls):
            wrong.append(f"sizeof {c_name}: C {table.get(f'sizeof {c_name}')}, ctypes "
                         f"{ctypes.sizeof(cls)}")
        c_fields = {k.split(".", 1)[1]: v for k, v in table.items()
                    if k.startswith(f"{c_name}.")}
        py_fields = {f[0]: getattr(cls, f[0]).offset for f in cls._fields_}
        if c_fields != py_fields:
            diff = sorted(set(c_fields.items()) ^ set(py_fields.items()))
            wrong.append(f"{c_name} fields differ (name, offset): {diff}")
    wrong += [f"{name}: C {table.get(name)}, Python {value}" for name, value in
              constants.items() if table.get(name) != value]
    if wrong:
        raise NativeLayoutError("the ctypes structures are not the C ones: "
                                + "; ".join(wrong))
