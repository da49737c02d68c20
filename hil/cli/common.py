"""What every ``hil-run`` parser shares: one-line usage errors and ``--debug``; how the
process ends."""

from __future__ import annotations

import argparse
import atexit
import os
import sys
from typing import NoReturn

from can_protocol.errors import OneLineErrorParser

__all__ = ["OneLineErrorParser", "debug_option", "exit_process"]


def debug_option() -> argparse.ArgumentParser:
    """A parent parser with ``--debug`` (show tracebacks), for every subcommand."""
    parent = argparse.ArgumentParser(add_help=False)
    parent.add_argument("--debug", action="store_true", help="show tracebacks")
    return parent


def exit_process(code: int) -> NoReturn:
    """End the process with exit status ``code`` once the command has returned (its files
    closed): the atexit handlers run and stdout/stderr are flushed, then ``os._exit``, which
    skips the C libraries' destructors at exit. An FMU's binary stays loaded to the end (a C++
    one cannot be unloaded) and its destructor may crash a finished run: PythonFMU 0.7.0's
    ``finalizePythonInterpreter`` reads freed memory there (valgrind), which glibc sometimes
    aborts on ("corrupted double-linked list"), and the run's verdict became exit -6.
    Under a profiler or a tracer (cProfile, coverage), which write their results at exit,
    the process ends the ordinary way (``sys.exit``)."""
    if sys.getprofile() is not None or sys.gettrace() is not None:
        sys.exit(code)
    atexit._run_exitfuncs()
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):  # a closed pipe: nothing left to tell
            pass
    os._exit(code)
