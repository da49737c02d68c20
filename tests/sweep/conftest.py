"""Fixtures of the sweep tests (their helpers are in sweep_helpers.py)."""

from __future__ import annotations

from pathlib import Path

import pytest
from sweep_helpers import SMALL_SWEEP, run_cli, write


@pytest.fixture(scope="session")
def small_sweep_file(tmp_path_factory) -> Path:
    return write(tmp_path_factory.mktemp("sweep_file"), "small.toml", SMALL_SWEEP)


@pytest.fixture(scope="session")
def local_sweep(tmp_path_factory, small_sweep_file) -> Path:
    """The small sweep on the default local cluster (2 worker processes); its folder."""
    work = tmp_path_factory.mktemp("local_sweep")
    done = run_cli(["sweep", str(small_sweep_file), "--out", str(work / "out"),
                    "--workers", "2"], work)
    assert done.returncode == 0, done.stderr
    return work / "out"
