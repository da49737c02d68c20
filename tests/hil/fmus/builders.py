"""Build the test FMUs of tests/hil/test_third_party*.py, and broken copies of them.

Nothing here imitates an FMU: every FMU is built by a real toolchain (PythonFMU, or gcc with
fmpy's FMI headers) and run through fmpy.
"""

from __future__ import annotations

import re
import shutil
import subprocess
import uuid
import zipfile
from collections.abc import Callable
from pathlib import Path

import fmpy

HERE = Path(__file__).resolve().parent


def build_pythonfmu(script: str, dest: Path) -> Path:
    """Build the PythonFMU model ``script`` (a file in this folder) into ``dest``."""
    from pythonfmu.builder import FmuBuilder

    dest.mkdir(parents=True, exist_ok=True)
    return Path(FmuBuilder.build_FMU(HERE / script, dest=dest))


def _fmi_headers() -> Path:
    return Path(fmpy.__file__).parent / "c-code"


ME_REALS = [  # name, causality, variability, unit, start, description
    ("ms", "parameter", "fixed", "kg", 317.5, "Sprung mass"),
    ("mu", "parameter", "fixed", "kg", 45.4, "Unsprung mass"),
    ("ks", "parameter", "fixed", "N/m", 20000.0, "Spring stiffness"),
    ("ku", "parameter", "fixed", "N/m", 192000.0, "Tire stiffness"),
    ("c_passive", "parameter", "fixed", "N.s/m", 1600.0, "Damping coefficient"),
    ("defl_threshold", "parameter", "fixed", "m", 0.01, "Event indicator threshold"),
    ("fail_at", "parameter", "fixed", "s", -1.0, "Derivatives fail from then on (if >= 0)"),
    ("zr", "input", "continuous", "m", 0.0, "Road height"),
    ("body_acc", "output", "continuous", "m/s2", None, "Body acceleration"),
    ("wheel_acc", "output", "continuous", "m/s2", None, "Wheel acceleration"),
    ("susp_defl", "output", "continuous", "m", None, "Deflection zs - zu"),
    ("body_vel", "output", "continuous", "m/s", None, "Body velocity"),
    ("wheel_vel", "output", "continuous", "m/s", None, "Wheel velocity"),
    ("defl_vel", "output", "continuous", "m/s", None, "Deflection velocity"),
    ("tire_load", "output", "continuous", "N", None, "Tire load ku (zu - zr)"),
]
_STATES = [("zs", "m"), ("vs", "m/s"), ("zu", "m"), ("vu", "m/s")]


def _me_model_description() -> str:
    units = sorted({u for *_x, u, _s, _d in ME_REALS})
    lines = ['<?xml version="1.0" encoding="UTF-8"?>',
             f'<fmiModelDescription fmiVersion="2.0" modelName="me_quarter_car" '
             f'guid="{{{uuid.uuid4()}}}" numberOfEventIndicators="1">',
             '  <ModelExchange modelIdentifier="me_quarter_car"/>', "  <UnitDefinitions>"]
    lines += [f'    <Unit name="{u}"/>' for u in units] + ["  </UnitDefinitions>",
                                                           "  <ModelVariables>"]
    for i, (name, caus, var, unit, start, desc) in enumerate(ME_REALS):
        st = f' start="{start}"' if start is not None else ""
        lines.append(f'    <ScalarVariable name="{name}" valueReference="{i}" '
                     f'causality="{caus}" variability="{var}" description="{desc}">'
                     f'<Real unit="{unit}"{st}/></ScalarVariable>')
    lines.append('    <ScalarVariable name="crossings" valueReference="0" causality="output" '
                 'variability="discrete" initial="calculated"><Integer/></ScalarVariable>')
    # continuous states (local, for the ModelStructure); their value references are unused
    base = len(ME_REALS) + 2  # 1-based index of the first state
    for j, (name, unit) in enumerate(_STATES):
        lines.append(f'    <ScalarVariable name="{name}" valueReference="{100 + j}" '
                     f'causality="local" variability="continuous" initial="exact">'
                     f'<Real unit="{unit}" start="0"/></ScalarVariable>')
    for j, (name, _unit) in enumerate(_STATES):
        lines.append(f'    <ScalarVariable name="der({name})" valueReference="{200 + j}" '
                     f'causality="local" variability="continuous">'
                     f'<Real derivative="{base + j}"/></ScalarVariable>')
    outputs = [i + 1 for i, r in enumerate(ME_REALS) if r[1] == "output"] + [len(ME_REALS) + 1]
    ders = [base + 4 + j for j in range(4)]
    lines += ["  </ModelVariables>", "  <ModelStructure>", "    <Outputs>"]
    lines += [f'      <Unknown index="{k}"/>' for k in outputs]
    lines += ["    </Outputs>", "    <Derivatives>"]
    lines += [f'      <Unknown index="{k}"/>' for k in ders]
    lines += ["    </Derivatives>", "    <InitialUnknowns>"]
    lines += [f'      <Unknown index="{k}"/>' for k in outputs + ders]
    lines += ["    </InitialUnknowns>", "  </ModelStructure>", "</fmiModelDescription>"]
    return "\n".join(lines) + "\n"


def _compiler() -> str:
    cc = shutil.which("cc") or shutil.which("gcc")
    if cc is None:
        raise RuntimeError("no C compiler (cc/gcc) on the PATH")
    return cc


def build_me_quarter_car(dest: Path, link_args: tuple[str, ...] = ()) -> Path:
    """Compile tests/hil/fmus/me_quarter_car.c into an FMI 2.0 Model Exchange FMU."""
    cc = _compiler()
    dest.mkdir(parents=True, exist_ok=True)
    so = dest / "me_quarter_car.so"
    subprocess.run([cc, "-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", "-fPIC", "-shared",
                    f"-I{_fmi_headers()}", str(HERE / "me_quarter_car.c"), "-o", str(so),
                    *link_args], check=True, capture_output=True, text=True)
    fmu = dest / "me_quarter_car.fmu"
    with zipfile.ZipFile(fmu, "w", zipfile.ZIP_DEFLATED) as zf:
        zf.writestr("modelDescription.xml", _me_model_description())
        zf.write(so, f"binaries/{fmpy.platform}/me_quarter_car.so")
    return fmu


def rewrite(src: Path, dst: Path, edit_xml: Callable[[str], str] | None = None,
            drop: Callable[[str], bool] | None = None) -> Path:
    """A copy of the FMU ``src`` with its modelDescription.xml edited and some files dropped."""
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dst, "w", zipfile.ZIP_DEFLATED) as zout:
        for item in zin.infolist():
            if drop is not None and drop(item.filename):
                continue
            data = zin.read(item.filename)
            if item.filename == "modelDescription.xml" and edit_xml is not None:
                data = edit_xml(data.decode("utf-8")).encode("utf-8")
            zout.writestr(item, data)
    return dst


def declare_units(src: Path, dst: Path, units: dict[str, tuple[str, float, str]]) -> Path:
    """Copy of a PythonFMU FMU whose variables declare units: name -> (unit, factor, base),
    e.g. {"DeflectionMM": ("mm", 1e-3, "m")}; the units get FMI UnitDefinitions."""
    base_exp = {"m": 'm="1"', "m/s": 'm="1" s="-1"', "m/s2": 'm="1" s="-2"',
                "N": 'kg="1" m="1" s="-2"', "A": 'A="1"'}

    def edit(xml: str) -> str:
        defs = "".join(f'<Unit name="{u}"><BaseUnit {base_exp[b]} factor="{f}"/></Unit>'
                       for u, f, b in {v for v in units.values()})
        # FMI 2 order: ... UnitDefinitions, TypeDefinitions, LogCategories, ... ModelVariables
        xml = re.sub(r"(<(?:TypeDefinitions|LogCategories|DefaultExperiment|VendorAnnotations"
                     r"|ModelVariables)[\s>])", f"<UnitDefinitions>{defs}</UnitDefinitions>\\1",
                     xml, count=1)
        for name, (unit, _f, _b) in units.items():
            pat = rf'(<ScalarVariable name="{re.escape(name)}"[^>]*>\s*<Real)'
            xml, n = re.subn(pat, rf'\1 unit="{unit}"', xml, count=1)
            if n != 1:
                raise ValueError(f"no Real variable {name} in the model description")
        return xml

    return rewrite(src, dst, edit)


def build_with_missing_library(dest: Path) -> Path:
    """The Model Exchange quarter car linked against a shared library that is deleted after
    the build: its binary cannot be loaded, like an FMU exported without its runtime (a
    missing libgfortran.so.3, seen in a trial)."""
    lib_dir = dest / "lib"
    lib_dir.mkdir(parents=True, exist_ok=True)
    (lib_dir / "dep.c").write_text("int hil_test_dependency(void) { return 1; }\n")
    lib = lib_dir / "libhiltestdep.so"
    subprocess.run([_compiler(), "-shared", "-fPIC", str(lib_dir / "dep.c"), "-o", str(lib)],
                   check=True, capture_output=True, text=True)
    fmu = build_me_quarter_car(dest, ("-Wl,--no-as-needed", f"-L{lib_dir}", "-lhiltestdep",
                                      f"-Wl,-rpath,{lib_dir}"))
    lib.unlink()
    return fmu


def build_crashing_at_exit(dest: Path) -> Path:
    """The Model Exchange quarter car linked against a library that stays loaded to the end
    (``-z nodelete``, like a C++ binary) and aborts in its destructor at process exit: what
    PythonFMU 0.7.0 does now and then (its ``finalizePythonInterpreter`` reads freed memory
    there), every time."""
    lib_dir = dest / "lib"
    lib_dir.mkdir(parents=True, exist_ok=True)
    (lib_dir / "crash.c").write_text(
        "#include <stdlib.h>\n"
        "int hil_test_dependency(void) { return 1; }\n"
        "__attribute__((destructor)) static void crash_at_exit(void) { abort(); }\n")
    lib = lib_dir / "libhiltestcrash.so"
    subprocess.run([_compiler(), "-shared", "-fPIC", "-Wl,-z,nodelete", str(lib_dir / "crash.c"),
                    "-o", str(lib)], check=True, capture_output=True, text=True)
    return build_me_quarter_car(dest, ("-Wl,--no-as-needed", f"-L{lib_dir}", "-lhiltestcrash",
                                       f"-Wl,-rpath,{lib_dir}"))
