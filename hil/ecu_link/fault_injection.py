"""Fault injection for a real-time run: frame faults in either direction, a killed ECU,
frozen sensors and a CPU hog.

Frame faults act in the bench's process: ``to-ecu`` on the frames the bench sends, before
they reach the bus; ``to-bench`` on the frames it receives, before they are decoded (the
trace still shows them as they were on the bus). A corrupted frame has one payload bit
flipped, which the CRC-8 always detects. Every injected fault is counted, and the discrete
ones (ECU killed or restarted, sensors frozen) are listed with their simulated time.
"""

from __future__ import annotations

import random
import subprocess
import sys
from collections import deque
from dataclasses import dataclass, field

import can

from hil.config import FaultPlan
from rt_process import child_setup

#: Which frames the faults hit (``--fault-direction``), the default first.
DIRECTIONS = ("both", "to-ecu", "to-bench")


@dataclass
class FrameFaults:
    """Drop, corrupt, duplicate or delay frames of one direction."""

    plan: FaultPlan
    rng: random.Random
    counts: dict[str, int] = field(default_factory=lambda: dict.fromkeys(
        ("frames", "dropped", "corrupted", "duplicated", "delayed"), 0))
    _held: deque = field(default_factory=deque)

    def process(self, msg: can.Message, now: float) -> list[can.Message]:
        """The frames to pass on now for ``msg`` (none, it, a corrupted copy, or two)."""
        p, r = self.plan, self.rng.random
        self.counts["frames"] += 1
        if p.drop and r() < p.drop:
            self.counts["dropped"] += 1
            return []
        if p.corrupt and r() < p.corrupt:
            data = bytearray(msg.data)
            bit = self.rng.randrange(8 * len(data))
            data[bit // 8] ^= 1 << (bit % 8)
            msg = _copy(msg, bytes(data))
            self.counts["corrupted"] += 1
        if p.delay and r() < p.delay:
            self._held.append((now + p.delay_s, msg))
            self.counts["delayed"] += 1
            return []
        if p.duplicate and r() < p.duplicate:
            self.counts["duplicated"] += 1
            return [msg, _copy(msg, bytes(msg.data))]
        return [msg]

    def release(self, now: float) -> list[can.Message]:
        """Delayed frames whose time has come."""
        out = []
        while self._held and self._held[0][0] <= now:
            out.append(self._held.popleft()[1])
        return out


def _copy(msg: can.Message, data: bytes) -> can.Message:
    return can.Message(timestamp=msg.timestamp, arbitration_id=msg.arbitration_id,
                       is_extended_id=msg.is_extended_id, data=data, check=False)


def frame_faults(plan: FaultPlan) -> tuple[FrameFaults | None, FrameFaults | None]:
    """(to-ecu, to-bench) frame-fault injectors for the plan (None where inactive)."""
    if not plan.any_frame_fault:
        return None, None
    rng = random.Random(plan.seed)
    tx = FrameFaults(plan, rng) if plan.direction in ("both", "to-ecu") else None
    rx = FrameFaults(plan, rng) if plan.direction in ("both", "to-bench") else None
    return tx, rx


def start_cpu_hog(cpu: int | None) -> subprocess.Popen:
    """A process that keeps one CPU busy (the bench's, when pinned) until killed.

    It runs at normal priority (SCHED_OTHER): a busy child that inherited the bench's
    SCHED_FIFO would never give the CPU back.
    """
    code = "import os\n"
    if cpu is not None:
        code += f"os.sched_setaffinity(0, {{{cpu}}})\n"
    code += "while True:\n    pass\n"
    return subprocess.Popen([sys.executable, "-c", code], preexec_fn=child_setup)
