"""Hooks for the test session of the bench's tests (those that load PythonFMU binaries)."""

from __future__ import annotations

import pytest

from hil.cli.common import exit_process

_EXIT: dict[str, int] = {}


def pytest_sessionfinish(session: pytest.Session, exitstatus: int) -> None:
    _EXIT["status"] = int(exitstatus)


@pytest.hookimpl(trylast=True)
def pytest_unconfigure(config: pytest.Config) -> None:
    """End the test process like ``hil-run`` (:func:`exit_process`): the tests load PythonFMU
    binaries in this process, and their destructor at exit reads freed memory (valgrind); an
    abort there would turn a passed session into a failed one."""
    if "status" in _EXIT:
        exit_process(_EXIT["status"])
