"""Ctrl-C (or SIGTERM) while ``hil-run`` loads its modules: one line and exit 130, no
traceback. ``hil.cli`` imports this module before anything else and calls :func:`loaded`
once the command's modules are in (``hil.cli.main``); nothing has run before then, so there
is nothing to write. Imported as a library (``hil.cli`` in a test), it changes nothing.

While the modules load, the stop signals are blocked, and a Ctrl-C then is acted on when
they are loaded. The threads the libraries start as they load (OpenBLAS's, for one) inherit
the block and keep it, so that a stop signal always reaches a thread that acts on it: one
that Linux gave to such a thread while the sweep's workers start with SIGINT ignored
(:mod:`sweep.cluster`) would be lost.
"""

from __future__ import annotations

import os
import signal
import sys
import threading

from hil.loop.interrupts import raise_on_sigterm  # light modules: the standard library's
from hil.record.verdict import EXIT_USER_STOP

PROG = "hil-run"
_STOP = {signal.SIGINT, signal.SIGTERM}

_previous: dict = {}


def _quit(signum: int, frame: object) -> None:
    os.write(2, f"{PROG}: interrupted while starting; nothing was run\n".encode())
    os._exit(EXIT_USER_STOP)


def loaded() -> None:
    """The modules are loaded: a stop signal that came meanwhile ends the process now; from
    then on SIGINT raises KeyboardInterrupt and SIGTERM :class:`~hil.loop.interrupts.
    Terminated` (:func:`~hil.loop.interrupts.raise_on_sigterm`), for the command to write
    its verdict."""
    if not _previous:
        return
    if _STOP & signal.sigpending():
        _quit(0, None)
    raise_on_sigterm()
    signal.pthread_sigmask(signal.SIG_UNBLOCK, _STOP)
    _previous.clear()


def _is_the_command() -> bool:
    """True in the ``hil-run`` process (the console script, or ``python -m hil.cli``, whose
    ``argv[0]`` is ``-m`` while the package loads)."""
    return sys.argv[:1] == ["-m"] or os.path.basename(sys.argv[0] if sys.argv else "") == PROG


if threading.current_thread() is threading.main_thread() and _is_the_command():
    for _sig in _STOP:
        _previous[_sig] = signal.signal(_sig, _quit)
    signal.pthread_sigmask(signal.SIG_BLOCK, _STOP)
