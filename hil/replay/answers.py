"""Which command answered which sensor frame, in a sequence of CAN frames.

Every usable Sensors frame is answered by one CurrentCommand that echoes its 4-bit E2E
counter (``sensor_counter``) in a state other than failsafe; failsafe commands repeat the
last counter and answer nothing. So the answer to Sensors frame i is the first such command
after it with its counter, before the next Sensors frame with the same counter (16 frames
on). The same pairing reads a recorded trace and a replay, so both are judged alike.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field

import can

from can_protocol import ECU_STATES, FrameCodec, e2e_crc

#: The frames the bench sends, which a replay feeds to the ECU.
BENCH_FRAMES = ("Sensors", "SensorsTrueVel", "BenchStatus")
#: The signals of a CurrentCommand that a replay compares.
COMMAND_SIGNALS = ("current", "c_demand", "ecu_state", "sensors_ideal")
_FAILSAFE = ECU_STATES["failsafe"]


@dataclass
class Answers:
    """The commands of a frame sequence, by the Sensors frame they answer."""

    sensor_times: list[float] = field(default_factory=list)  # [s] of each Sensors frame
    sensor_counters: list[int] = field(default_factory=list)
    answers: list[dict | None] = field(default_factory=list)  # COMMAND_SIGNALS, or None
    failsafe_commands: int = 0
    unpaired_commands: int = 0  # a normal-state command no pending Sensors frame matched
    corrupt_commands: int = 0  # wrong CRC or length: not read

    def head(self, n: int) -> Answers:
        """The first ``n`` Sensors frames and their answers (the counts unchanged)."""
        return Answers(self.sensor_times[:n], self.sensor_counters[:n], self.answers[:n],
                       self.failsafe_commands, self.unpaired_commands, self.corrupt_commands)

    def unanswered_tail(self, t_end: float, window_s: float) -> int:
        """How many of the last Sensors frames, sent within ``window_s`` [s] of ``t_end``,
        have no answer: a record that ended before their answer could come."""
        n = 0
        for t, answer in zip(reversed(self.sensor_times), reversed(self.answers), strict=True):
            if answer is not None or t < t_end - window_s:
                break
            n += 1
        return n


def first_answered(frames: Sequence[can.Message], codec: FrameCodec) -> int:
    """Index in ``frames`` of the Sensors frame the first recorded command answers (the
    ECU listened from there on), or 0 when no command was recorded."""
    sensors, command = codec.frame_id("Sensors"), codec.frame_id("CurrentCommand")
    for k, msg in enumerate(frames):
        if msg.arbitration_id != command:
            continue
        echo = int(codec.decode_payload("CurrentCommand", msg.data)["sensor_counter"])
        for j in range(k - 1, -1, -1):
            if frames[j].arbitration_id == sensors and codec.counter_of(frames[j]) == echo:
                return j
        return 0
    return 0


def pair_answers(events: Iterable[tuple[float, can.Message]], codec: FrameCodec) -> Answers:
    """Pair the CurrentCommand frames of ``events`` ((time [s], frame), in order) with the
    Sensors frames they answer."""
    sensors, command = codec.frame_id("Sensors"), codec.frame_id("CurrentCommand")
    out = Answers()
    pending: dict[int, int] = {}  # counter -> index of the Sensors frame awaiting its answer
    for t, msg in events:
        if msg.arbitration_id == sensors:
            counter = codec.counter_of(msg)
            pending[counter] = len(out.answers)  # an older one with this counter: unanswered
            out.sensor_times.append(t)
            out.sensor_counters.append(counter)
            out.answers.append(None)
        elif msg.arbitration_id == command:
            _take_command(out, pending, msg, codec)
    return out


def _take_command(out: Answers, pending: dict[int, int], msg: can.Message,
                  codec: FrameCodec) -> None:
    layout = codec.layout("CurrentCommand")
    data = bytes(msg.data)
    if (len(data) != layout.length
            or data[layout.crc_byte] != e2e_crc(layout.frame_id, data, layout.crc_byte)):
        out.corrupt_commands += 1
        return
    values = codec.decode_payload("CurrentCommand", msg.data)
    if int(values["ecu_state"]) == _FAILSAFE:
        out.failsafe_commands += 1
        return
    index = pending.pop(int(values["sensor_counter"]), None)
    if index is None:
        out.unpaired_commands += 1
        return
    out.answers[index] = {k: values[k] for k in COMMAND_SIGNALS}

