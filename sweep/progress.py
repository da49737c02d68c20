"""The sweep's progress line: done / total, failures, runs per second and time left.

On a terminal the line is rewritten in place (at most every 0.2 s); elsewhere (a log file, a
test) a new line is printed at most every ``every_s`` seconds, and always at the end.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import TextIO


def _duration(seconds: float) -> str:
    seconds = int(round(seconds))
    if seconds < 60:
        return f"{seconds} s"
    if seconds < 3600:
        return f"{seconds // 60} min {seconds % 60:02d} s"
    return f"{seconds // 3600} h {seconds % 3600 // 60:02d} min"


class Progress:
    """Counts of a sweep's runs and the line that shows them."""

    def __init__(self, total: int, already: int, stream: TextIO, every_s: float = 5.0,
                 clock: Callable[[], float] = time.monotonic):
        self.total = total
        self.done = already
        self.ran = 0
        self.failed = 0
        self.stream = stream
        self.tty = bool(getattr(stream, "isatty", lambda: False)())
        self.every_s = 0.2 if self.tty else every_s
        self.clock = clock
        self.t0 = clock()
        self._shown = -1e9

    @property
    def runs_per_s(self) -> float | None:
        """Runs finished per second of wall time in this session (None before the first)."""
        wall = self.clock() - self.t0
        return self.ran / wall if self.ran and wall > 0 else None

    def line(self) -> str:
        """``done/total done, N failed, R runs/s, T left``."""
        rate = self.runs_per_s
        text = f"sweep: {self.done}/{self.total} done, {self.failed} failed"
        if rate:
            text += f", {rate:.2f} runs/s, {_duration((self.total - self.done) / rate)} left"
        return text

    def update(self, failed: bool) -> None:
        """One run finished (``failed``: it did not end with a summary of its own)."""
        self.done += 1
        self.ran += 1
        self.failed += bool(failed)
        now = self.clock()
        if now - self._shown >= self.every_s or self.done == self.total:
            self._shown = now
            self.show()

    def show(self) -> None:
        """Print the line now."""
        if self.tty:
            self.stream.write("\r" + self.line() + "\x1b[K")
        else:
            self.stream.write(self.line() + "\n")
        self.stream.flush()

    def finish(self) -> None:
        """End the line (a terminal's cursor goes to the next line)."""
        if self.tty:
            self.stream.write("\n")
            self.stream.flush()
