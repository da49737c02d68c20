"""Build on first use, cache by source hash, concurrent builds, the plant-fmu command."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from fmpy.validation import validate_fmu

import plant_fmu
from plant_fmu import build, cli

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture
def cache(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    monkeypatch.setenv("SUSPENSION_HIL_FMU_DIR", str(tmp_path / "cache"))
    return tmp_path / "cache"


def test_built_on_first_use_then_cached(cache: Path) -> None:
    path = plant_fmu.fmu_path("mr_damper_rig", 2)
    assert path.is_file() and path.is_relative_to(cache / build.source_hash())
    stamp = path.stat().st_mtime_ns
    assert plant_fmu.fmu_path("mr_damper_rig", 2) == path
    assert path.stat().st_mtime_ns == stamp
    assert not [p for p in path.parent.iterdir() if p.name.startswith(".build")]


def test_changed_sources_give_a_new_build(cache: Path, tmp_path: Path,
                                          monkeypatch: pytest.MonkeyPatch) -> None:
    copy = tmp_path / "c"
    shutil.copytree(build.C_DIR, copy)
    monkeypatch.setattr(build, "C_DIR", copy)
    before = plant_fmu.fmu_path("mr_damper_rig", 2)
    damper = copy / "physics" / "mr_damper.c"
    damper.write_text(damper.read_text() + "\n/* changed */\n")
    after = plant_fmu.fmu_path("mr_damper_rig", 2)
    assert after != before and after.is_file() and before.is_file()


@pytest.mark.slow  # compiles in three processes at once (2 s idle, 10 s on a loaded machine)
def test_concurrent_builds_are_safe(cache: Path) -> None:
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    cmd = [sys.executable, "-c", "import plant_fmu; print(plant_fmu.fmu_path('quarter_car', 3))"]
    procs = [subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, text=True)
             for _ in range(3)]
    outs = [p.communicate(timeout=120)[0].strip() for p in procs]
    assert all(p.returncode == 0 for p in procs)
    assert len(set(outs)) == 1
    assert validate_fmu(outs[0]) == []


@pytest.mark.slow  # compiles all four FMUs
def test_cli_build_and_path(cache: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert cli.main(["build"]) == 0
    built = capsys.readouterr().out.split()
    assert len(built) == 4 and all(Path(p).is_file() for p in built)
    assert cli.main(["path", "--model", "mr_damper_rig", "--fmi", "3"]) == 0
    assert capsys.readouterr().out.strip() in built


def test_missing_compiler_is_a_one_line_error(tmp_path: Path) -> None:
    env = {"PATH": str(tmp_path), "PYTHONPATH": str(ROOT),
           "SUSPENSION_HIL_FMU_DIR": str(tmp_path / "cache")}
    proc = subprocess.run([sys.executable, "-m", "plant_fmu.cli", "path"], env=env,
                          capture_output=True, text=True)
    assert proc.returncode == 1
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "no C compiler" in lines[0]
