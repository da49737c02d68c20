"""Ctrl-C and SIGTERM at any moment of a run.

- In the tick loop (:class:`Interrupts`): the first SIGINT/SIGTERM asks the loop to stop after
  the current tick; a second one stops at once (KeyboardInterrupt).
- Elsewhere in ``hil-run`` (:func:`raise_on_sigterm`): SIGINT raises KeyboardInterrupt (as
  Python does) and SIGTERM raises :class:`Terminated`, a KeyboardInterrupt, so that a run
  stopped by either one writes its verdict the same way.
- While something must be written whole (a verdict, a sweep's table, the ECU stopped and its
  counts read), :func:`deferred_interrupts` holds both signals and raises the
  KeyboardInterrupt at the end of the block instead.

Python runs signal handlers in the main thread only; in other threads these are no-ops.
"""

from __future__ import annotations

import signal
import threading
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager

#: The signals a user stops a run with.
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised where SIGINT raises KeyboardInterrupt."""


def interrupt_for(signum: int) -> KeyboardInterrupt:
    """The exception a stop signal raises: KeyboardInterrupt (SIGINT), Terminated (SIGTERM)."""
    return Terminated() if signum == signal.SIGTERM else KeyboardInterrupt()


def stop_words(what: BaseException | int | None) -> str:
    """How the user stopped the run (the exception raised, or the signal number), in words:
    ``Ctrl-C`` or ``SIGTERM``."""
    return "SIGTERM" if isinstance(what, Terminated) or what == signal.SIGTERM else "Ctrl-C"


def _in_main_thread() -> bool:
    return threading.current_thread() is threading.main_thread()


def _raise(signum: int, frame: object) -> None:
    raise interrupt_for(signum)


def raise_on_sigterm() -> None:
    """From now on SIGTERM raises :class:`Terminated` (and SIGINT KeyboardInterrupt)."""
    if _in_main_thread():
        signal.signal(signal.SIGINT, signal.default_int_handler)
        signal.signal(signal.SIGTERM, _raise)


class Interrupts:
    """First SIGINT/SIGTERM asks the loop to stop after the tick; a second one stops at once."""

    def __init__(self) -> None:
        self.count = 0
        self.at_wall: float | None = None
        self.signum: int | None = None
        self.stop: Callable[[], None] = lambda: None
        self._old: dict = {}

    def __enter__(self) -> Interrupts:
        for sig in STOP_SIGNALS:
            self._old[sig] = signal.signal(sig, self._handle)
        return self

    def _handle(self, signum: int, frame: object) -> None:
        self.count += 1
        if self.count == 1:
            self.at_wall = time.time()
            self.signum = signum
            self.stop()
        else:
            raise interrupt_for(signum)

    def __exit__(self, *exc: object) -> None:
        for sig, old in self._old.items():
            signal.signal(sig, old)


class Held:
    """The stop signals that came while held: how many, and the first one's exception."""

    def __init__(self) -> None:
        self.count = 0
        self.first: KeyboardInterrupt | None = None

    def _handle(self, signum: int, frame: object) -> None:
        self.count += 1
        if self.first is None:
            self.first = interrupt_for(signum)


@contextmanager
def deferred_interrupts(reraise: bool = True) -> Iterator[Held]:
    """Hold SIGINT and SIGTERM during the block, so that what it writes is written whole;
    at its end, raise the first one held (unless ``reraise`` is False, or an exception is
    already on its way out). Outside the main thread the block runs as it is."""
    held = Held()
    if not _in_main_thread():
        yield held
        return
    old = {sig: signal.signal(sig, held._handle) for sig in STOP_SIGNALS}
    try:
        yield held
    finally:
        for sig, handler in old.items():
            signal.signal(sig, handler)
    if reraise and held.first is not None:
        raise held.first
