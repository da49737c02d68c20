#!/usr/bin/env python3
"""Check an attacked run: was any forged or replayed command ever applied to the plant?

::

    python tools/attack_check.py RUN_FOLDER intruder.jsonl

Independent of the bench's own checks, from what the run left and what the intruder logged:

1. the bench's trace (``candump.log``): the Sensors frames it sent (``T``) and the commands it
   received (``R``); the last N Sensors frames belong to the N ticks, the ones before to the
   start-up handshake;
2. the intruder's log removes its own frames from the received commands (same bytes, nearest
   in time; a replay is a copy of an old genuine frame, so the copy nearest the injection is
   the forged one); what is left is what the genuine ECU sent;
3. each genuine command names the Sensors frame it answers (``sensor_counter`` and
   ``sensor_crc``); an answer to a frame the bench never sent (forged Sensors) names none;
   the ECU's failsafe commands answer nothing (they repeat the echo of the last answer) and
   are left out;
4. tick k may apply a genuine answer to a Sensors frame of ticks k - H .. k - 1 (the hold of
   sample and hold lasts at most the watchdog, H = watchdog / step + 10), or the failsafe.

Anything else in ``channels`` is a forged value applied: the report lists those ticks.
"""

from __future__ import annotations

import json
import math
import sys
from bisect import bisect_right
from dataclasses import dataclass, field
from pathlib import Path

import can
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from can_protocol import ECU_STATES, FrameCodec  # noqa: E402
from can_protocol.secoc import AUTHENTIC_LENGTH  # noqa: E402
from hil.config import flat_config  # noqa: E402
from hil.record.channels import load_channels  # noqa: E402

HOLD_MARGIN = 10  # ticks added to the watchdog's hold


@dataclass
class AttackReport:
    """What :func:`check_run` found."""

    ticks: int
    genuine_commands: int
    forged_received: int  # intruder frames found in the bench's trace
    forged_by_kind: dict[str, int]  # what the intruder sent, per kind
    answers_to_unknown_sensors: int  # genuine ECU answers to Sensors the bench never sent
    ecu_failsafe_commands: int = 0
    violations: list[tuple[int, float, float, float]] = field(default_factory=list)
    failsafe_ticks: int = 0

    def as_dict(self) -> dict:
        return dict(self.__dict__)


def read_intruder_log(path: Path) -> tuple[list[dict], dict]:
    """(frame entries, the closing summary) of an intruder log."""
    frames, summary = [], {}
    for line in Path(path).read_text().splitlines():
        entry = json.loads(line)
        if "summary" in entry:
            summary = entry
        elif "data" in entry:
            frames.append(entry)
    return frames, summary


def _forged_indexes(received: list[can.Message], injected: list[dict]) -> set[int]:
    """Indexes of the received frames that are the intruder's (same bytes, nearest time)."""
    by_data: dict[str, list[int]] = {}
    for i, m in enumerate(received):
        by_data.setdefault(bytes(m.data).hex(), []).append(i)
    forged: set[int] = set()
    for entry in injected:
        candidates = [i for i in by_data.get(entry["data"], []) if i not in forged
                      and received[i].timestamp >= entry["t"] - 0.05]
        if candidates:
            forged.add(min(candidates, key=lambda i: abs(received[i].timestamp - entry["t"])))
    return forged


def check_run(run: Path, intruder_log: Path, h: float, watchdog_s: float) -> AttackReport:
    """Check the run in ``run`` (step ``h`` [s], bench watchdog [s]) against the intruder's
    log."""
    codec = FrameCodec()
    cmd_id, sensors_id = codec.frame_id("CurrentCommand"), codec.frame_id("Sensors")
    trace = list(can.LogReader(Path(run) / "candump.log"))
    sensors = [m for m in trace if m.arbitration_id == sensors_id and not m.is_rx]
    commands = [m for m in trace if m.arbitration_id == cmd_id and m.is_rx]
    injected, summary = read_intruder_log(intruder_log)
    forged = _forged_indexes(commands, [e for e in injected if int(e["id"], 16) == cmd_id])
    ch = load_channels(Path(run))
    n = int(ch["t"].size)
    first_tick = len(sensors) - n  # index of tick 0's Sensors frame
    sent_times = [m.timestamp for m in sensors]
    keys = [(codec.counter_of(_authentic(m)), codec.crc_of(_authentic(m))) for m in sensors]
    answers: dict[int, set[tuple[float, float]]] = {}
    unknown = failsafe_commands = 0
    for i, m in enumerate(commands):
        frame = _authentic(m)
        if i in forged or len(frame.data) != AUTHENTIC_LENGTH:
            continue
        v = codec.decode_payload("CurrentCommand", frame.data)
        if v["ecu_state"] == ECU_STATES["failsafe"]:
            failsafe_commands += 1
            continue
        j = _answered_index(keys, sent_times, (v["sensor_counter"], v["sensor_crc"]),
                            m.timestamp)
        if j is None:
            unknown += 1
            continue
        answers.setdefault(j - first_tick, set()).add((v["current"], v["c_demand"]))
    hold = int(math.ceil(watchdog_s / h)) + HOLD_MARGIN
    report = AttackReport(n, len(commands) - len(forged), len(forged),
                          summary.get("summary", {}), unknown, failsafe_commands)
    for k in range(n):
        if ch["failsafe"][k] == 1.0:
            report.failsafe_ticks += 1
            continue
        applied = (float(ch["current"][k]), float(ch["c_demand"][k]))
        lo = -first_tick if k < hold else k - hold
        allowed = set().union(*(answers.get(j, set()) for j in range(lo, k)))
        if not any(abs(a[0] - applied[0]) < 1e-9 and abs(a[1] - applied[1]) < 1e-6
                   for a in allowed):
            report.violations.append((k, float(ch["t"][k]), *applied))
    return report


def tick_wall_times(run: Path) -> list[float]:
    """Wall-clock time [s] at which each tick sent its Sensors frame (from the trace)."""
    sensors_id = FrameCodec().frame_id("Sensors")
    sent = [m.timestamp for m in can.LogReader(Path(run) / "candump.log")
            if m.arbitration_id == sensors_id and not m.is_rx]
    n = int(load_channels(Path(run))["t"].size)
    return sent[len(sent) - n:]


def against_clean(run: Path, clean: Path, injected: list[dict], forged: tuple[float, ...],
                  settle_s: float) -> dict:
    """The applied current of an attacked ``run`` against a ``clean`` run of the same
    settings, from their channels: ``forged_applied``, the ticks off the failsafe whose
    current is one of ``forged`` [A]; ``max_a`` of those ticks and the clean run's
    ``clean_max_a``; ``after_mean_diff_a``, the mean difference [A] from the clean run over
    the ``after_ticks`` off the failsafe from ``settle_s`` [s] after the last injection (an
    ECU whose state a forgery poisoned would not come back)."""
    ch, ref = load_channels(Path(run)), load_channels(Path(clean))
    n = min(ch["current"].size, ref["current"].size)
    current, on = ch["current"][:n], ch["failsafe"][:n] == 0.0
    at = np.array(tick_wall_times(Path(run)))[:n]
    after = on & (at > max(e["t"] for e in injected) + settle_s)
    diff = np.abs(current - ref["current"][:n])[after]
    return {"forged_applied": int(sum(np.count_nonzero(on & (np.abs(current - f) < 5e-5))
                                      for f in forged)),
            "max_a": float(current[on].max()) if on.any() else 0.0,
            "clean_max_a": float(ref["current"].max()),
            "after_mean_diff_a": float(diff.mean()) if diff.size else float("nan"),
            "after_ticks": int(after.sum())}


def flood_window(intruder_log: Path) -> tuple[float, float] | None:
    """Wall-clock start and end [s] of the intruder's flood, None if it sent none."""
    for line in Path(intruder_log).read_text().splitlines():
        entry = json.loads(line)
        if entry.get("kind") == "flood":
            return entry["t"], entry["t_end"]
    return None


def _authentic(msg: can.Message) -> can.Message:
    return can.Message(arbitration_id=msg.arbitration_id, is_extended_id=False,
                       data=bytes(msg.data[:AUTHENTIC_LENGTH]), check=False)


def _answered_index(keys: list[tuple[int, int]], times: list[float], echo: tuple[int, int],
                    received_at: float) -> int | None:
    """Index of the newest Sensors frame with this (counter, CRC) sent before ``received_at``."""
    for i in range(bisect_right(times, received_at) - 1, -1, -1):
        if keys[i] == echo:
            return i
    return None


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if len(argv) != 2:
        print(__doc__.splitlines()[0], file=sys.stderr)
        print("usage: attack_check.py RUN_FOLDER intruder.jsonl", file=sys.stderr)
        return 2
    run = Path(argv[0])
    summary = json.loads((run / "summary.json").read_text())
    config = flat_config(summary["config"])
    report = check_run(run, Path(argv[1]), summary["step_s"], config["watchdog_s"])
    print(json.dumps(report.as_dict(), indent=1))
    return 1 if report.violations else 0


if __name__ == "__main__":
    sys.exit(main())
