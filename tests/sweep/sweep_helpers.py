"""Helpers of the sweep tests: sweep files, the real command in its own process, the table.

A module of its own (not conftest), so that ``from sweep_helpers import ...`` cannot pick up
another folder's conftest when several test folders are collected in one run."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]

#: 2 controllers x 2 roads x 2 speeds x 2 seeds, short roads: the grid of the run tests.
SMALL_SWEEP = """
[grid]
controller = ["passive", "mixed"]
road = ["bump", "iso8608"]
speed = [10.0, 20.0]
seed = [0, 1]
[fixed]
duration = 2.0
sensors = "estimated"
[set]
c_max = 3200.0
"""


def write(folder: Path, name: str, text: str) -> Path:
    """Write ``text`` to ``folder/name``; the path."""
    path = folder / name
    path.write_text(text)
    return path


def cli(args: list[str], cwd: Path, timeout: float = 180.0, **popen) -> subprocess.Popen:
    """``hil-run ARGS`` in its own process (and session, so that Ctrl-C can reach its group
    as a terminal's would)."""
    return subprocess.Popen([sys.executable, "-m", "hil.cli", *args], cwd=cwd,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env=dict(os.environ, PYTHONPATH=str(REPO), TMPDIR=str(cwd)),
                            start_new_session=True, **popen)


def run_cli(args: list[str], cwd: Path, timeout: float = 180.0) -> subprocess.CompletedProcess:
    """``hil-run ARGS`` to its end (killed after ``timeout`` s)."""
    proc = cli(args, cwd)
    try:
        out, err = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        proc.kill()
        out, err = proc.communicate()
        pytest.fail(f"hil-run {' '.join(args)} ran over {timeout} s:\n{out}\n{err}")
    return subprocess.CompletedProcess(proc.args, proc.returncode, out, err)


def table(out: Path) -> list[dict]:
    """The rows of ``out/results.parquet``."""
    import pyarrow.parquet as pq

    return pq.read_table(out / "results.parquet").to_pylist()


def stored(out: Path) -> dict[str, dict]:
    """The stored run summaries of a sweep folder, by key."""
    return {p.parent.name: json.loads(p.read_text()) for p in (out / "runs").glob("*/summary.json")}
