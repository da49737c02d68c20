"""hil-run on real SocketCAN: vcan0 in a Linux guest, the ECU as its own process, candump.

The guest runs the host's own interpreter and repository (Python about 20 times slower), so
the run is short and slow (100 Hz, 2 s) and the checks are about the traffic, not timing.
"""

import json
from collections import Counter

import numpy as np
import pytest

from can_protocol import FrameCodec, load_database
from hil.record.channels import load_channels

#: The guest's image, its boot and the run inside it (600 s allowed to the run).
pytestmark = [pytest.mark.guest, pytest.mark.timeout(1200)]


def test_hil_run_on_vcan0_matches_candump(guest_project):
    import plant_fmu

    plant_fmu.fmu_path("quarter_car", 2)  # built on the host: the guest's root is read-only
    result = guest_project(
        ["hil-run", "--interface", "socketcan", "--channel", "vcan0", "--rate", "100",
         "--duration", "2", "--compare", "none", "--no-plots", "--quiet",
         "--ecu-start-timeout", "400", "--accept-degraded", "--out", "/run/out/run"],
        timeout_s=600, wait_for_can=False).check()
    run = result.out_dir / "run"
    s = json.loads((run / "summary.json").read_text())
    # the emulated CPU is ~20 times slower: real time is not the subject here, the bus is
    assert s["status"] in ("completed", "degraded") and s["mode"] == "realtime"
    assert s["can"]["interface"] == "socketcan" and s["can"]["channel"] == "vcan0"
    assert "SocketCAN vcan0 exists" not in s["can"].get("reason", "")  # given, not guessed

    db = load_database()
    candump = result.candump_frames()
    for msg in candump:  # candump's own file decodes with the DBC, frame by frame
        db.decode_message(msg.arbitration_id, msg.data)
    bench = list(__import__("can").LogReader(run / "candump.log"))
    assert len(bench) == s["can"]["trace_frames"] > 200
    # the bench's trace is exactly what crossed vcan0 while it ran: every frame it logged is
    # in candump's file, and the only frames it did not log are the ECU's after the run
    # (its failsafe commands and last status until it is stopped)
    key = lambda m: (m.arbitration_id, bytes(m.data))  # noqa: E731
    wire, logged = Counter(map(key, candump)), Counter(map(key, bench))
    assert not logged - wire
    extra = wire - logged
    sensors_id = FrameCodec().frame_id("Sensors")
    t_last_sensor = max(m.timestamp for m in candump if m.arbitration_id == sensors_id)
    ecu_ids = {FrameCodec().frame_id(n) for n in ("CurrentCommand", "EcuStatus")}
    late = [m for m in candump if key(m) in extra and m.timestamp > t_last_sensor]
    assert all(k[0] in ecu_ids for k in extra)
    assert len(late) >= sum(extra.values())
    assert len(candump) - sum(extra.values()) == len(bench)
    on_bus = [m for m in candump if m.timestamp <= t_last_sensor]

    # decoded sensor values equal the recorded channels (to the DBC's resolution)
    codec = FrameCodec()
    sensors = [codec.decode_payload("Sensors", m.data) for m in on_bus
               if m.arbitration_id == codec.frame_id("Sensors")]
    ch = load_channels(run)
    n = ch["t"].size
    assert n == 200
    tail = sensors[-n:]  # the first ones are the start-up handshake
    for name, resolution in (("body_acc", 0.002), ("wheel_acc", 0.02), ("susp_defl", 1e-5)):
        sent = np.array([f[name] for f in tail])
        assert np.max(np.abs(sent - ch[name])) <= resolution / 2 + 1e-9, name

    # no E2E errors on either side
    for name, counts in s["can"]["e2e"].items():
        assert counts.get("wrong_crc", 0) == 0, name
    ecu_counts = s["ecu"]["counters"]
    assert all(c.get("wrong_crc", 0) == 0 and c.get("repeated", 0) == 0
               for c in ecu_counts.values())
    assert ecu_counts["Sensors"]["lost_frames"] == 0
