"""Feeding recorded bench frames to an ECU, in their recorded order and timing.

- :func:`replay_in_process`: the ECU's own node (``ecu.node.EcuNode``, the code ``ecu-run``
  runs) in this process, on the recorded clock (:mod:`hil.replay.clock`): each frame is
  handled at its time, and between frames the node is polled at its own deadlines
  (watchdog, failsafe, status) as its receive loop would. Deterministic: the same trace
  gives the same answers.
- :func:`replay_external`: a real ECU on a bus (``ecu-run`` or a device on ``can0``): the
  frames are sent paced on the wall clock at their recorded spacing, the answers received
  meanwhile. Start the ECU fresh, so that its E2E counters and filters start as in the run.

Both return the frames in the order they happened, as ``(time [s], frame)``.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence

import can

from ecu.node import EcuNode
from hil.replay.recording import RecordedRun

_MIN_POLL_S = 1e-4  # [s] the finest step of the recorded clock between polls
_STAMP_SANE_S = 10.0  # [s] a receive timestamp further from now is not wall clock
SETTLE_S = 0.5  # [s] to wait for the last answers of an external ECU

Event = tuple[float, can.Message]


class Outbox:
    """Where the in-process ECU's frames go: kept in the order sent (a bus's place)."""

    def __init__(self) -> None:
        self.sent: list[can.Message] = []

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        """Keep ``msg``."""
        self.sent.append(msg)


def _collect(box: Outbox, t: float, events: list[Event]) -> None:
    events.extend((t, m) for m in box.sent)
    box.sent.clear()


def _poll_until(node: EcuNode, box: Outbox, now: float, until: float,
                events: list[Event]) -> None:
    """Poll the node at each of its deadlines from ``now`` up to (not at) ``until``."""
    while True:
        due = now + max(node.next_deadline(now), _MIN_POLL_S)
        if due >= until:
            return
        now = due
        node.poll(now)
        _collect(box, now, events)


def replay_in_process(run: RecordedRun, feed: Sequence[can.Message], times: Sequence[float],
                      controller: str | None = None) -> list[Event]:
    """Feed ``feed`` at ``times`` [s] to the run's ECU (or one with ``controller``) in this
    process."""
    box = Outbox()
    node = EcuNode(box, run.codec(), run.core(controller), run.node_config())
    events: list[Event] = []
    now = times[0] if times else 0.0
    for msg, t in zip(feed, times, strict=True):
        at = max(now, t)
        _poll_until(node, box, now, at, events)
        now = at
        events.append((at, msg))
        node.handle(msg, at)
        node.poll(at)
        _collect(box, at, events)
    return events


def _receive_until(bus: can.BusABC, deadline: float, keep: set[int],
                   events: list[Event]) -> None:
    """Receive until ``deadline`` (perf_counter [s]); keep the frames of IDs ``keep`` with
    their arrival time (the bus's receive timestamp, wall clock [s])."""
    while (remaining := deadline - time.perf_counter()) > 0:
        msg = bus.recv(remaining)
        if msg is not None and msg.arbitration_id in keep:
            now = time.time()
            stamp = msg.timestamp if abs(msg.timestamp - now) < _STAMP_SANE_S else now
            events.append((stamp, msg))


def replay_external(bus: can.BusABC, feed: Sequence[can.Message], keep: set[int],
                    settle_s: float = SETTLE_S,
                    progress: Callable[[int], None] | None = None) -> list[Event]:
    """Send ``feed`` on ``bus`` at its recorded spacing; the frames of IDs ``keep`` that
    come back meanwhile (and ``settle_s`` after), all in order of time: the wall clock of
    each send and each receive timestamp, so that answers read late still follow the frame
    they answer."""
    events: list[Event] = []
    if not feed:
        return events
    t0, first = time.perf_counter(), feed[0].timestamp
    for k, msg in enumerate(feed):
        _receive_until(bus, t0 + (msg.timestamp - first), keep, events)
        out = can.Message(arbitration_id=msg.arbitration_id, data=bytes(msg.data),
                          is_extended_id=msg.is_extended_id, check=False)
        events.append((time.time(), out))
        bus.send(out)
        if progress is not None and k % 1000 == 0:
            progress(k)
    _receive_until(bus, time.perf_counter() + settle_s, keep, events)
    events.sort(key=lambda e: e[0])
    return events
