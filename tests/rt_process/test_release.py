"""The real-time set-up of a process is given back after the run."""

import os

import pytest

from rt_process import prepare_realtime, release_realtime


@pytest.mark.skipif(len(os.sched_getaffinity(0)) < 2, reason="needs two CPUs")
def test_release_gives_back_the_cpus_of_before():
    """A process that runs the bench in-process (a test session) is on all its CPUs again
    after the run: CI ran later real-time tests on one CPU, bench and ECU on it together,
    after an in-process run had pinned the test process."""
    before = os.sched_getaffinity(0)
    cpu = max(before)
    notes = prepare_realtime(cpu, lock_memory=False, fifo=False)
    try:
        assert f"pinned to CPU {cpu}" in notes and os.sched_getaffinity(0) == {cpu}
    finally:
        release_realtime()
    assert os.sched_getaffinity(0) == before
