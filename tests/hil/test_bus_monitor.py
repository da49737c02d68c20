"""The bus monitor, a real process on a real UDP multicast group: it counts every frame on
the bus, per ID, and it never waits on its socket, so no sender pays for waking it."""

from __future__ import annotations

import random
import time
from pathlib import Path

import can
import pytest

from can_protocol.bus_options import CanBusOptions
from can_protocol.transport import open_bus
from hil.record.bus_monitor import POLL_S, BusMonitor

pytestmark = pytest.mark.slow


@pytest.fixture
def monitored(tmp_path):
    group = f"239.74.{random.randint(1, 254)}.{random.randint(1, 254)}"
    monitor = BusMonitor(CanBusOptions.of(interface="udp_multicast", channel=group), tmp_path)
    assert monitor.wait_ready(60.0), (tmp_path / "bus_monitor.log").read_text()
    bus = open_bus(interface="udp_multicast", channel=group)
    yield monitor, bus
    bus.shutdown()
    if monitor.proc.poll() is None:
        monitor.stop()


def _wchan(pid: int) -> str:
    return Path(f"/proc/{pid}/wchan").read_text().strip()


def test_every_frame_is_counted_by_id_even_a_burst_within_one_sleep(monitored):
    monitor, bus = monitored
    sent = {0x100: 700, 0x110: 300, 0x555: 1000}
    for can_id, n in sent.items():
        for i in range(n):  # 2,000 frames in a few ms: they wait while the monitor sleeps
            bus.send(can.Message(arbitration_id=can_id, data=i.to_bytes(8, "little"),
                                 is_extended_id=False, is_fd=can_id == 0x555))
    time.sleep(5 * POLL_S)
    counts = monitor.stop()
    assert counts["per_id"] == {f"0x{i:03X}": n for i, n in sent.items()}
    assert counts["frames"] == sum(sent.values()) and counts["fd_frames"] == sent[0x555]
    assert counts["socket_drops"] == 0


def test_the_monitor_sleeps_and_is_never_blocked_on_its_socket(monitored):
    monitor, bus = monitored
    where = []
    for _ in range(200):  # a frame every 2 ms, as a 500 Hz bench would send
        bus.send(can.Message(arbitration_id=0x110, data=bytes(8), is_extended_id=False))
        where.append(_wchan(monitor.proc.pid))
        time.sleep(0.002)
    assert "hrtimer_nanosleep" in where  # it sleeps between its reads ...
    assert not [w for w in where if "poll" in w or "select" in w]  # ... never in select
    assert monitor.stop()["frames"] == 200
