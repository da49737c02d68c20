"""MDF4 round trips: the channels and the CAN trace of real runs, read back with asammdf and
python-can and compared with what the run recorded and reported."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import can
import cantools
import numpy as np
import pytest
from asammdf import MDF

from can_protocol.codec import FrameCodec, FrameFormat, database_path
from hil.config import RunConfig
from hil.loop.tick import channel_layout
from hil.record.channels import RAW_NAME, ChannelRecorder, load_channels
from hil.record.mdf import header_properties
from hil.record.metrics import summarize
from hil.record.trace import TraceRecorder
from hil.run import execute

REPO = Path(__file__).resolve().parents[2]


def test_offline_channels_mdf4_has_units_comments_metadata_and_the_run(tmp_path):
    out = tmp_path / "off"
    s = execute(RunConfig(offline=True, out=out, duration=1.0, compare="passive-damper",
                          plots=False, quiet=True, channels_csv=True), say=lambda _: None)
    names, units = channel_layout()
    mdf = MDF(out / "channels.mf4")
    try:
        for name, unit in zip(names[1:], units[1:], strict=True):
            sig = mdf.get(name)
            assert sig.unit == unit, name
            assert sig.comment, f"{name} has no comment"
            assert sig.samples.size == 1000
        props = header_properties(mdf)
    finally:
        mdf.close()
    assert props["controller"] == "mixed" and props["damper"] == "mr"
    assert props["road.name"] == "bump" and props["mode"] == "offline"
    assert float(props["rate_hz"]) == 1000.0
    ch = load_channels(out)
    # the CSV (written on request by another writer) holds the same numbers
    csv = np.loadtxt(out / "channels.csv", delimiter=",", skiprows=1)
    for i, name in enumerate(names):
        np.testing.assert_allclose(ch[name], csv[:, i], rtol=1e-8, atol=1e-12)
    # the summary's metrics are those of the MDF4's channels
    again = summarize(ch, c_min=1200.0, c_max=3500.0)
    for key, value in s["metrics"].items():
        assert again[key] == pytest.approx(value, rel=1e-12), key
    base = MDF(out / "baseline" / "channels.mf4")
    try:
        assert header_properties(base)["controller"] == "passive"
    finally:
        base.close()
    assert not (out / RAW_NAME).exists()


def test_a_recorder_that_never_closes_leaves_the_raw_file_readable(tmp_path):
    names, units = ["t", "x"], ["s", "m"]
    rec = ChannelRecorder(tmp_path, names, units, 10)
    for k in range(6):
        rec.record((k * 0.1, k * k))
    rec.flush()  # what the loop does every 100 ms; then the process dies
    ch = load_channels(tmp_path)
    np.testing.assert_array_equal(ch["x"], [0, 1, 4, 9, 16, 25])
    assert not (tmp_path / "channels.mf4").exists()
    rec.close()
    assert not (tmp_path / RAW_NAME).exists()
    np.testing.assert_array_equal(load_channels(tmp_path)["x"], [0, 1, 4, 9, 16, 25])


@pytest.mark.realtime
def test_realtime_trace_mf4_matches_candump_and_decodes_to_the_run(tmp_path):
    out = tmp_path / "rt"
    res = subprocess.run([sys.executable, "-m", "hil.cli", "--duration", "1", "--compare",
                          "none", "--no-plots", "--quiet", "--trace-format", "mf4", "--out",
                          str(out)], capture_output=True, text=True, timeout=120, cwd=REPO,
                         env=dict(os.environ, PYTHONPATH=str(REPO)))
    assert res.returncode in (0, 3), res.stderr[-2000:]  # 3: degraded by a busy machine
    summary = json.loads((out / "summary.json").read_text())
    logged = list(can.LogReader(out / "candump.log"))
    with can.io.MF4Reader(out / "trace.mf4") as reader:
        from_mdf = list(reader)
    assert len(from_mdf) == len(logged) == summary["can"]["trace_frames"]
    for a, b in zip(logged, from_mdf, strict=True):
        assert (a.arbitration_id, bytes(a.data), a.is_rx) == (b.arbitration_id, bytes(b.data),
                                                               b.is_rx)
    # the MDF master never goes back: a frame the socket stamped before the previous one
    # gets the previous one's time
    monotonic = np.maximum.accumulate([m.timestamp for m in logged])
    np.testing.assert_allclose([m.timestamp for m in from_mdf], monotonic, rtol=0, atol=2e-6)
    # asammdf decodes the bus logging with the DBC; the values are those cantools decodes
    # from candump.log, and the sensor frames carry the recorded channels (quantised)
    db = cantools.database.load_file(database_path())
    mdf = MDF(out / "trace.mf4")
    try:
        decoded = mdf.extract_bus_logging({"CAN": [(database_path(), 0)]})
        current = decoded.get("CurrentCommand.current").samples
        body_acc = decoded.get("Sensors.body_acc").samples
    finally:
        mdf.close()
    commands = [db.decode_message(m.arbitration_id, m.data) for m in logged
                if m.arbitration_id == db.get_message_by_name("CurrentCommand").frame_id]
    np.testing.assert_allclose(current, [c["current"] for c in commands], atol=1e-9)
    ch = load_channels(out)
    ticks = ch["t"].size
    np.testing.assert_allclose(body_acc[-ticks:], np.round(ch["body_acc"] / 0.002) * 0.002,
                               atol=1e-9)
    applied = ch["current"][ch["failsafe"] == 0]
    assert np.isin(np.round(applied, 4), np.round(current, 4)).all()
    _assert_one_time_axis(out, summary, ticks)


def _assert_one_time_axis(out: Path, summary: dict, ticks: int) -> None:
    """channels.mf4 and trace.mf4 start at the wall time of the same t = 0 (tick 0's
    deadline, as summary.json says), and on that axis each Sensors frame leaves after the
    deadline of the tick that computed it: tick k starts at t = k h and records (and sends)
    the plant at t = (k + 1) h."""
    with MDF(out / "channels.mf4") as channels, MDF(out / "trace.mf4") as trace:
        assert channels.header.start_time == trace.header.start_time
        assert channels.header.start_time.isoformat() == summary["realtime"]["t0_utc"]
        frames = trace.get("CAN_DataFrame")
        t_rows = channels.get("body_acc").timestamps
    h = 1.0 / summary["realtime"]["rate_hz"]
    sensors_id = cantools.database.load_file(database_path()).get_message_by_name(
        "Sensors").frame_id
    sent = frames.timestamps[(frames.samples["CAN_DataFrame.ID"] == sensors_id)
                             & (frames.samples["CAN_DataFrame.Dir"] == 1)]
    assert sent[0] < -0.5  # the standstill's frames come before t = 0
    lag = sent[-ticks:] - (t_rows - h)  # the last `ticks` Sensors frames are the ticks' own
    assert lag.min() > -1e-4 and np.median(lag) < 0.5 * h, (lag.min(), np.median(lag))


def test_channels_and_trace_mf4_start_at_the_same_t0(tmp_path):
    """Both files carry the t = 0 they are given, the trace's master is the time since it
    (negative before), and python-can reads the frames back at their own wall times."""
    t0 = 1_797_941_976.25
    trace = TraceRecorder(tmp_path, "vcan0", "mf4")
    stamps = [t0 - 0.5, t0 - 0.001, t0 + 0.0002, t0 + 0.0012]
    for k, stamp in enumerate(stamps):
        trace.write(can.Message(arbitration_id=0x100 + k, data=[k] * 8, timestamp=stamp),
                    rx=False)
    trace.t0_wall_s = t0
    trace.close()
    rec = ChannelRecorder(tmp_path, ["t", "x"], ["s", "m"], 3)
    for k in range(3):
        rec.record((k * 1e-3, float(k)))
    rec.t0_wall_s = t0
    rec.close()
    with MDF(tmp_path / "channels.mf4") as channels, MDF(tmp_path / "trace.mf4") as mdf:
        assert channels.header.start_time == mdf.header.start_time
        assert channels.header.start_time.timestamp() == pytest.approx(t0, abs=1e-6)
        np.testing.assert_allclose(mdf.get("CAN_DataFrame").timestamps,
                                   np.array(stamps) - t0, atol=1e-6)
        np.testing.assert_allclose(channels.get("x").timestamps, [0.0, 1e-3, 2e-3])
    with can.io.MF4Reader(tmp_path / "trace.mf4") as reader:
        np.testing.assert_allclose([m.timestamp for m in reader], stamps, rtol=0, atol=1e-6)


def test_trace_mf4_keeps_can_fd_frames_and_asammdf_decodes_them(tmp_path):
    """CAN FD frames (--fd: 8 bytes with bit rate switch; SecOC: 20 bytes) keep their data,
    EDL and BRS in trace.mf4, beside classic ones; asammdf decodes the signals."""
    codec = FrameCodec(frame_format=FrameFormat(fd=True, bitrate_switch=True))
    values = {"body_acc": 1.5, "wheel_acc": -3.0, "susp_defl": 0.004}
    fd = codec.encode("Sensors", values, timestamp=1_797_941_976.0)
    classic = FrameCodec().encode("Sensors", values, timestamp=1_797_941_976.001)
    long = can.Message(arbitration_id=0x300, data=bytes(range(20)), is_fd=True,
                       bitrate_switch=False, timestamp=1_797_941_976.002)
    trace = TraceRecorder(tmp_path, "vcan0", "mf4")
    for msg in (fd, classic, long):
        trace.write(msg, rx=False)
    trace.close()
    with can.io.MF4Reader(tmp_path / "trace.mf4") as reader:
        back = list(reader)
    assert [(m.is_fd, m.bitrate_switch, bytes(m.data)) for m in back] == [
        (True, True, bytes(fd.data)), (False, False, bytes(classic.data)),
        (True, False, bytes(range(20)))]
    with MDF(tmp_path / "trace.mf4") as mdf:
        decoded = mdf.extract_bus_logging({"CAN": [(database_path(), 0)]})
        acc = decoded.get("body_acc").samples
    assert list(acc) == pytest.approx([1.5, 1.5], abs=0.01)
