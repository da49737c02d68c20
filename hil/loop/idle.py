"""What the real-time loop does in its idle time: write the records to disk, a bounded
piece per call, in the slack of the period after a tick (``RealtimeScheduler.run(idle=...)``),
never inside the tick's task."""

from __future__ import annotations

import time

from hil.record.channels import ChannelRecorder
from hil.record.trace import TraceRecorder

FLUSH_PERIOD_S = 0.1  # how old the newest rows on disk may be, in wall-clock time [s]
FRAMES_PER_CALL = 16  # trace frames formatted per idle call (about 5 us each)


class IdleWriter:
    """Every ``FLUSH_PERIOD_S`` the channel rows recorded since the last flush and the trace
    file's buffer go to disk; in between, up to ``FRAMES_PER_CALL`` queued trace frames are
    formatted. Each call is a bounded piece of work."""

    def __init__(self, recorder: ChannelRecorder, trace: TraceRecorder):
        self.recorder = recorder
        self.trace = trace
        self._next_flush = time.monotonic() + FLUSH_PERIOD_S
        self.calls = 0

    def __call__(self) -> None:
        self.calls += 1
        now = time.monotonic()
        if now >= self._next_flush:
            self._next_flush = now + FLUSH_PERIOD_S
            self.recorder.flush()
            self.trace.drain(FRAMES_PER_CALL)
            self.trace.flush_file()
            return
        self.trace.drain(FRAMES_PER_CALL)
