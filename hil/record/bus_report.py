"""What a real-time run's summary says of its reception: every refused frame by kind, the
read budget, the kernel's drops, SecOC, the marks of a second sender and the ticks it cost
(:mod:`can_protocol.intrusion`), and the bus monitor's per-ID counts."""

from __future__ import annotations

import time

from can_protocol import FrameCodec
from hil.ecu_link.bus_link import BusLink
from hil.record.trace import TraceRecorder


def reception_report(link: BusLink, codec: FrameCodec, trace: TraceRecorder,
                     monitor_counts: dict | None, socket_drops: int | None) -> dict:
    """The ``can`` entries of the summary that tell how the bench received (docs/hil.md)."""
    st, policy = link.stats, link.policy
    ours = {f"0x{codec.frame_id(n):X}" for n in codec.layouts}
    monitor = None
    if monitor_counts is not None:
        monitor = dict(monitor_counts)
        monitor["foreign_ids"] = {k: v for k, v in monitor_counts.get("per_id", {}).items()
                                  if k not in ours}
    return {
        "rejected": link.rejections.as_dict(),
        "intrusion": link.watch.report(time.time(), {n: codec.frame_id(n) for n in codec.layouts}),
        "untrusted_ticks": st.untrusted_ticks,
        "burst_max": link.watch.burst_max(),
        "command_frames_accepted": st.commands_accepted,
        "answers_repeated": st.answers_repeated,
        "command_frames_rejected": link.command_errors,
        "own_frames_heard": st.own_echoes,
        "ecu_failsafe_commands": st.ecu_failsafe_commands,
        "receive": {"kernel_filter": st.kernel_filter,
                    "budget_frames": policy.drain_frames,
                    "budget_us": round(policy.drain_s * 1e6, 1),
                    "budget_hits": st.drain_budget_hits,
                    "max_frames_per_read": st.drain_max_frames,
                    "socket_drops": socket_drops},
        "secoc": None if policy.secoc is None else dict(policy.secoc.counts),
        "bus_monitor": monitor,
        "rejects_log": {"file": trace.rejects_path.name, "lines": trace.rejects_logged,
                        "not_logged": trace.rejects_not_logged},
    }
