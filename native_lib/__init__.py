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
from collections.abc import Sequence
from pathlib import Path

__all__ = ["CFLAGS", "NativeBuildError", "find_compiler", "library_path", "load_library"]

CFLAGS = ("-std=c99", "-O2", "-ffp-contract=off", "-fno-fast-math", "-Wall", "-Wextra",
          "-Werror", "-fPIC", "-shared")


class NativeBuildError(Exception):
    """No C compiler, an unwritable cache, or sources the compiler rejected (one line)."""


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


def library_path(name: str, sources: Sequence[Path], include_dirs: Sequence[Path]) -> Path:
    """Where library ``name`` built from ``sources`` lives in the cache (built or not)."""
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
    cmd = [*cc.split(), *CFLAGS, *[f"-I{d}" for d in include_dirs], "-o", tmp,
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
