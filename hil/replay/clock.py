"""The clock an in-process replay runs the ECU on: the recorded one, with the gaps the
recorded ECU did not see.

The trace holds the bench's send times, not the ECU's receive times. Between them lies the
ECU's own scheduling: on a loaded machine the bench may stall 25 ms between two Sensors
frames while the ECU, stalled as well, never polls its 20 ms watchdog in that gap, finds the
next frame waiting and goes on as if nothing happened. A replay on the bench's times alone
would time out there, reset the estimator and differ from then on. What the ECU did is in
the trace: it sends a failsafe command the moment its watchdog trips. So the replay clock
follows the recorded times, except that a gap between two Sensors frames with no failsafe
command from the ECU in it is shortened to half the watchdog, and one with a failsafe
command is made at least a watchdog long (the command echoes the counter of the last frame
the ECU had, which names the gap).
"""

from __future__ import annotations

from collections.abc import Sequence

import can

from can_protocol import ECU_STATES, FrameCodec

_FAILSAFE = ECU_STATES["failsafe"]
_PAST_WATCHDOG_S = 1e-3  # [s] a timed-out gap is made this much longer than the watchdog


def _timed_out_gaps(record: Sequence[can.Message], codec: FrameCodec) -> tuple[list[int],
                                                                              set[int]]:
    """The indices in ``record`` of the Sensors frames, and the numbers i of the gaps (from
    Sensors frame i to i + 1) in which the ECU's watchdog tripped. A failsafe command echoes
    the counter of the last Sensors frame the ECU had: the gap after that frame."""
    sensors, command = codec.frame_id("Sensors"), codec.frame_id("CurrentCommand")
    layout = codec.layout("CurrentCommand")
    positions: list[int] = []
    last_with_counter: dict[int, int] = {}  # counter -> number of the latest Sensors frame
    gaps: set[int] = set()
    for k, msg in enumerate(record):
        if msg.arbitration_id == sensors:
            last_with_counter[codec.counter_of(msg)] = len(positions)
            positions.append(k)
        elif msg.arbitration_id == command and len(msg.data) == layout.length:
            values = codec.decode_payload("CurrentCommand", msg.data)
            if int(values["ecu_state"]) == _FAILSAFE:
                i = last_with_counter.get(int(values["sensor_counter"]))
                if i is not None:
                    gaps.add(i)
    return positions, gaps


def ecu_clock(record: Sequence[can.Message], codec: FrameCodec, watchdog_s: float) -> list[float]:
    """The replay time [s] of every frame of ``record`` (same order, same length)."""
    positions, timed_out = _timed_out_gaps(record, codec)
    times = [m.timestamp for m in record]
    out = list(times)
    anchor_rec = anchor_out = times[0] if times else 0.0
    n = 0  # Sensors frames passed
    for k, t in enumerate(times):
        if n < len(positions) and positions[n] == k:
            if n:
                gap = max(0.0, t - anchor_rec)
                gap = (max(gap, watchdog_s + _PAST_WATCHDOG_S) if n - 1 in timed_out
                       else min(gap, 0.5 * watchdog_s))
                anchor_out += gap
            anchor_rec = t
            n += 1
            out[k] = anchor_out
        else:  # a frame between two Sensors frames keeps its offset, within half a watchdog
            out[k] = anchor_out + min(max(0.0, t - anchor_rec), 0.5 * watchdog_s)
    return out
