"""Compile the plant FMUs from the shipped C sources with the machine's C compiler.

The FMUs are cached under ``$SUSPENSION_HIL_FMU_DIR/<hash>/`` or
``${XDG_CACHE_HOME:-~/.cache}/suspension-hil/fmu/<hash>/``, where ``<hash>`` covers every
source file, so a change of the sources gives a fresh build. Each FMU is built in a
temporary directory and renamed into place, so concurrent builds are safe.
"""

from __future__ import annotations

import hashlib
import importlib.util
import os
import subprocess
import tempfile
import uuid
import zipfile
from pathlib import Path

from fmpy import platform, platform_tuple

import native_lib

from . import codegen
from .errors import BuildError, CompilerNotFoundError, UnknownModelError
from .variables import MODELS, ModelSpec

C_DIR = Path(__file__).parent / "c"
GLUE_SOURCES = ("glue/instance.c", "glue/solver.c")
INCLUDE_DIRS = ("glue", "physics", "models")
CFLAGS = ("-std=c99", "-O2", "-Wall", "-Wextra", "-Wpedantic", "-Werror", "-fPIC", "-shared",
          "-fvisibility=hidden")
FMI_VERSIONS = (2, 3)


def fmi_header_dir() -> Path:
    """Directory of the FMI 2.0/3.0 headers installed with fmpy (``fmpy/c-code``)."""
    spec = importlib.util.find_spec("fmpy")
    if spec is None or spec.origin is None:
        raise BuildError("fmpy is not installed: its FMI headers (fmpy/c-code) are needed")
    path = Path(spec.origin).parent / "c-code"
    if not (path / "fmi2Functions.h").is_file():
        raise BuildError(f"FMI headers not found in {path}")
    return path


def find_compiler() -> str:
    """The C compiler: ``$CC``, else ``cc``, ``gcc`` or ``clang`` on the PATH."""
    cc = native_lib.find_compiler()
    if cc is None:
        raise CompilerNotFoundError(
            "no C compiler found: install gcc (e.g. apt-get install gcc) or set CC"
        )
    return cc


def _hashed_files() -> list[tuple[str, Path]]:
    here = Path(__file__).parent
    files = sorted(p for p in C_DIR.rglob("*") if p.suffix in (".c", ".h"))
    named = [("c/" + p.relative_to(C_DIR).as_posix(), p) for p in files]
    return named + [(n, here / n) for n in ("variables.py", "codegen.py", "build.py")]


def source_hash() -> str:
    """Hash of every input of the build (C sources, variable table, generators)."""
    h = hashlib.sha256()
    for name, path in _hashed_files():
        h.update(name.encode())
        h.update(b"\0")
        h.update(path.read_bytes())
    return h.hexdigest()[:16]


def cache_dir() -> Path:
    """Directory of the FMUs built from the current sources."""
    root = os.environ.get("SUSPENSION_HIL_FMU_DIR")
    if root:
        base = Path(root).expanduser()
    else:
        xdg = os.environ.get("XDG_CACHE_HOME") or str(Path("~/.cache").expanduser())
        base = Path(xdg) / "suspension-hil" / "fmu"
    return base / source_hash()


def guid(spec: ModelSpec, fmi_version: int) -> str:
    """GUID / instantiation token: a UUID derived from the sources and the model."""
    name = f"{spec.identifier}-fmi{fmi_version}-{source_hash()}"
    return "{" + str(uuid.uuid5(uuid.NAMESPACE_URL, "suspension-hil:" + name)) + "}"


def _spec(model: str) -> ModelSpec:
    try:
        return MODELS[model]
    except KeyError:
        raise UnknownModelError(f"unknown model {model!r}; choose from {sorted(MODELS)}") from None


def _platform_dir(fmi_version: int) -> str:
    return platform if fmi_version == 2 else platform_tuple


def fmu_file(model: str, fmi_version: int) -> Path:
    """Where the FMU of ``model`` for ``fmi_version`` lives in the cache (built or not)."""
    if fmi_version not in FMI_VERSIONS:
        raise UnknownModelError(f"FMI version must be 2 or 3, not {fmi_version!r}")
    return cache_dir() / f"fmi{fmi_version}" / f"{_spec(model).identifier}.fmu"


def build_fmu(model: str, fmi_version: int, dest: Path | None = None) -> Path:
    """Compile and package one FMU; returns its path (default: its place in the cache)."""
    spec = _spec(model)
    dest = dest or fmu_file(model, fmi_version)
    cc = find_compiler()
    try:
        dest.parent.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise BuildError(f"cannot create the FMU cache {dest.parent} ({e.strerror}); "
                         "set SUSPENSION_HIL_FMU_DIR to a writable directory") from e
    token = guid(spec, fmi_version)
    sources = [*GLUE_SOURCES, f"glue/fmi{fmi_version}_api.c", *spec.c_sources]
    with tempfile.TemporaryDirectory(prefix=f".build-{spec.identifier}-", dir=dest.parent) as t:
        tmp = Path(t)
        gen = tmp / "gen"
        gen.mkdir()
        (gen / "model_vars.h").write_text(codegen.c_header(spec, token))
        (gen / "model_vars.c").write_text(codegen.c_table(spec))
        lib = tmp / f"{spec.identifier}.so"
        cmd = [*cc.split(), *CFLAGS, f"-I{fmi_header_dir()}", f"-I{gen}",
               *[f"-I{C_DIR / d}" for d in INCLUDE_DIRS],
               "-o", str(lib), *[str(C_DIR / s) for s in sources], str(gen / "model_vars.c"),
               "-lm"]
        proc = subprocess.run(cmd, capture_output=True, text=True)
        if proc.returncode != 0:
            raise BuildError(f"compiling {spec.identifier} (FMI {fmi_version}) failed:\n"
                             f"{' '.join(cmd)}\n{proc.stderr}")
        md = (codegen.model_description_fmi2 if fmi_version == 2
              else codegen.model_description_fmi3)(spec, token)
        zpath = tmp / "out.fmu"
        with zipfile.ZipFile(zpath, "w", zipfile.ZIP_DEFLATED) as z:
            z.writestr("modelDescription.xml", md)
            z.write(lib, f"binaries/{_platform_dir(fmi_version)}/{spec.identifier}.so")
            if fmi_version == 3:
                _add_sources(z, spec, sources, gen)
        os.replace(zpath, dest)
    return dest


def _add_sources(z: zipfile.ZipFile, spec: ModelSpec, sources: list[str], gen: Path) -> None:
    """Put the C sources and a buildDescription.xml into ``sources/`` of an FMI 3.0 FMU."""
    headers = sorted({p.relative_to(C_DIR).as_posix()
                      for d in INCLUDE_DIRS for p in (C_DIR / d).glob("*.h")})
    for rel in [*sources, *headers]:
        z.write(C_DIR / rel, f"sources/{rel}")
    z.write(gen / "model_vars.h", "sources/gen/model_vars.h")
    z.write(gen / "model_vars.c", "sources/gen/model_vars.c")
    z.writestr("sources/buildDescription.xml", codegen.build_description(
        spec.identifier, [*sources, "gen/model_vars.c"], [*INCLUDE_DIRS, "gen"]))


def ensure_fmu(model: str, fmi_version: int) -> Path:
    """The cached FMU, built first if it is missing."""
    path = fmu_file(model, fmi_version)
    if not path.is_file():
        build_fmu(model, fmi_version, path)
    return path


def build_all() -> list[Path]:
    """Rebuild every model for every FMI version; returns the FMU paths."""
    return [build_fmu(m, v) for m in MODELS for v in FMI_VERSIONS]
