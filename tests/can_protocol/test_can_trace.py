"""Trace inspection on logs written here by python-can's candump-format writer."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import can
import numpy as np
import pytest
from asammdf import MDF, Signal

from can_protocol import FrameCodec, database_path
from can_protocol.trace import decode_trace, read_trace, trace_stats
from can_protocol.trace_cli import main
from hil.record.mdf import CAN_FRAME_DTYPE, write_can_frames

PERIOD = 0.001


def _sensors(k: int) -> dict[str, float]:
    return {"body_acc": 0.25 * k - 3.0, "wheel_acc": -2.5 * k + 40.0, "susp_defl": 1e-3 * k}


def _write_log(path: Path, n: int = 60) -> dict:
    """Sensors every 1 ms (+-0.1 ms alternating jitter), with one corrupted frame, one repeat
    and a gap of 2 lost frames; CurrentCommand 0.2 ms after each Sensors frame."""
    codec = FrameCodec()
    writer = can.CanutilsLogWriter(str(path), channel="vcan0")
    t0 = 1_700_000_000.0
    sent = []
    for k in range(n):
        t = t0 + k * PERIOD + (0.0001 if k % 2 else -0.0001)
        msg = codec.encode("Sensors", _sensors(k), timestamp=t)
        if k in (20, 21):  # lost: encoded (counter advances) but never written
            continue
        if k == 30:  # corrupted in transit
            msg.data[3] ^= 0x10
        writer.on_message_received(msg)
        if k == 40:  # repeated (same counter, same data)
            writer.on_message_received(
                can.Message(
                    timestamp=t + 5e-5,
                    arbitration_id=msg.arbitration_id,
                    is_extended_id=False,
                    data=msg.data,
                )
            )
        cmd = {
            "current": 0.01 * k,
            "c_demand": 50.0 * k,
            "sensor_counter": k % 16,
            "sensor_crc": k,
            "ecu_state": 0,
            "sensors_ideal": 0,
        }
        writer.on_message_received(codec.encode("CurrentCommand", cmd, timestamp=t + 2e-4))
        sent.append(k)
    writer.stop()
    return {"sent": sent}


def test_stats_counts_cycle_and_e2e(tmp_path: Path) -> None:
    log = tmp_path / "run.log"
    _write_log(log)
    messages = read_trace(log)
    assert len(messages) == 58 + 1 + 58
    stats = trace_stats(messages)
    sensors, cmd = stats[0x110], stats[0x100]
    assert sensors.name == "Sensors" and cmd.name == "CurrentCommand"
    assert sensors.count == 59 and cmd.count == 58
    # the 2 dropped frames, and the corrupted one: the next good frame shows a gap of 1
    assert (sensors.counter_gaps, sensors.lost_frames) == (2, 3)
    assert sensors.repeated == 1 and sensors.crc_errors == 1
    assert cmd.lost_frames == 0  # no command was encoded for 20, 21: no gap in its counter
    assert cmd.crc_errors == 0 and cmd.repeated == 0
    # 59 timestamps from k=0 to k=59 (with a 0.05 ms repeat): mean = span / 58
    span = 59 * PERIOD + 0.0001 - (-0.0001)  # last k=59 is odd (+), first k=0 is even (-)
    assert sensors.cycle_mean == pytest.approx(span / 58, abs=1e-7)  # epoch float: ~0.2 us
    assert sensors.nominal_cycle == pytest.approx(0.001)
    assert sensors.cycle_min == pytest.approx(5e-5, abs=2e-6)
    assert sensors.cycle_max == pytest.approx(3 * PERIOD, abs=3e-4)
    assert sensors.cycle_std > 0


def test_decode_values_and_status(tmp_path: Path) -> None:
    log = tmp_path / "run.log"
    _write_log(log)
    rows = [r for r in decode_trace(read_trace(log)) if r.name == "Sensors"]
    statuses = [r.status for r in rows]
    assert statuses.count("WRONG_CRC") == 1 and statuses.count("REPEATED") == 1
    assert statuses.count("LOST") == 2  # after the dropped pair and after the corrupted one
    good = [r for r in rows if r.status == "OK"]
    k = round(good[5].values["susp_defl"] / 1e-3)
    for key, want in _sensors(k).items():
        assert good[5].values[key] == pytest.approx(want, abs=0.02)


def test_cantools_decode_reads_our_log(tmp_path: Path) -> None:
    log = tmp_path / "run.log"
    _write_log(log, n=10)
    text = log.read_text()
    out = subprocess.run(
        [sys.executable, "-m", "cantools", "decode", str(database_path())],
        input=text,
        capture_output=True,
        text=True,
        check=True,
        timeout=60,
    ).stdout
    found = [float(x) for x in re.findall(r"body_acc: (-?[\d.]+) m/s2", out)]
    assert found == pytest.approx([_sensors(k)["body_acc"] for k in range(10)], abs=1e-3)
    currents = [float(x) for x in re.findall(r"current: (-?[\d.]+) A", out)]
    assert currents == pytest.approx([0.01 * k for k in range(10)], abs=1e-4)


def test_cli_decode_stats_plot(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    log = tmp_path / "run.log"
    _write_log(log)
    assert main(["stats", str(log)]) == 0
    out = capsys.readouterr().out
    assert re.search(r"110\s+Sensors\s+59\s+1\.000", out)
    assert main(["decode", str(log)]) == 0
    out = capsys.readouterr().out
    assert "WRONG_CRC" in out and "body_acc=" in out
    csv_path = tmp_path / "out.csv"
    assert main(["decode", str(log), "--csv", str(csv_path)]) == 0
    header = csv_path.read_text().splitlines()[0].split(",")
    assert header[:6] == ["timestamp", "t", "channel", "id", "name", "e2e"]
    assert "Sensors.body_acc" in header and "CurrentCommand.current" in header
    png = tmp_path / "p.png"
    assert main(["plot", str(log), "body_acc", "CurrentCommand.current", "-o", str(png)]) == 0
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.parametrize(
    ("content", "pattern"),
    [
        (None, "no such file"),
        ("this is not a log\n", "cannot parse"),
        ("(1.0) vcan0 1G0#00\n", "cannot parse"),
    ],
)
def test_cli_one_line_errors(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], content: str | None, pattern: str
) -> None:
    log = tmp_path / "bad.log"
    if content is not None:
        log.write_text(content)
    assert main(["stats", str(log)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("can-trace: error:") and pattern in err and "\n" not in err


def test_cli_ambiguous_signal(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    log = tmp_path / "run.log"
    _write_log(log, n=5)
    assert main(["plot", str(log), "counter", "-o", str(tmp_path / "x.png")]) == 2
    assert "Message.counter" in capsys.readouterr().err


def test_stats_show_the_marks_of_a_second_sender(tmp_path: Path,
                                                 capsys: pytest.CaptureFixture[str]) -> None:
    """The bench's view (``T`` its own frames, ``R`` the others'): a burst of three commands
    8 ahead, a command repeating a counter with other data, and a Sensors frame someone else
    sent on the bench's own ID."""
    codec, ecu = FrameCodec(), FrameCodec()
    log = tmp_path / "candump.log"
    writer = can.CanutilsLogWriter(str(log), channel="vcan0")
    t0 = 1_700_000_000.0

    def command(k: int, counter: int | None = None, current: float = 1.0) -> can.Message:
        values = {"current": current, "c_demand": 2000.0, "sensor_counter": k % 16,
                  "sensor_crc": 0, "ecu_state": 0, "sensors_ideal": 0}
        if counter is None:
            return ecu.encode("CurrentCommand", values, timestamp=t0 + k * PERIOD + 2e-4)
        return can.Message(timestamp=t0 + k * PERIOD + 3e-4, arbitration_id=0x100,
                           is_extended_id=False, data=codec.encode_payload(
                               "CurrentCommand", dict(values, current=2.7183), counter))

    for k in range(60):
        sensors = codec.encode("Sensors", _sensors(k), timestamp=t0 + k * PERIOD)
        sensors.is_rx = False
        writer.on_message_received(sensors)
        genuine = command(k)
        writer.on_message_received(genuine)
        if k == 20:
            for i in range(3):
                writer.on_message_received(command(k, (k + 8 + i) % 16))
        if k == 40:
            writer.on_message_received(command(k, k % 16))
            spoof = codec.encode_payload("Sensors", _sensors(0), (k + 1) % 16)
            writer.on_message_received(can.Message(timestamp=t0 + k * PERIOD + 4e-4,
                                                   arbitration_id=0x110, is_extended_id=False,
                                                   data=spoof))
    writer.stop()
    stats = trace_stats(read_trace(log))
    assert stats[0x100].second_sender == {"interleaved": 3, "duplicate_counter": 1}
    assert stats[0x110].second_sender == {"own_id": 1}
    assert main(["stats", str(log)]) == 0
    out = capsys.readouterr().out
    assert re.search(r"100\s+CurrentCommand\s+duplicate_counter 1, interleaved 3", out)
    assert re.search(r"110\s+Sensors\s+own_id 1", out)


def test_a_clean_trace_has_no_mark(tmp_path: Path) -> None:
    log = tmp_path / "run.log"
    _write_log(log)  # losses, a corrupted frame, a true repeat: one sender each
    assert all(not st.second_sender for st in trace_stats(read_trace(log)).values())


def test_a_file_that_is_not_a_trace_is_refused(tmp_path: Path,
                                               capsys: pytest.CaptureFixture[str]) -> None:
    """A run's channels.mf4 (MDF4 without CAN bus logging) and text without a frame are
    refused in one line, exit 2; an empty log and an MDF4 trace of 0 frames are traces."""
    channels = tmp_path / "channels.mf4"
    with MDF(version="4.10") as mdf:
        mdf.append([Signal(np.arange(5.0), np.arange(5) * 1e-3, name="body_acc", unit="m/s2")])
        mdf.save(channels)
    junk = tmp_path / "notes.asc"
    junk.write_text("these are notes, not frames\n")
    for path in (channels, junk):
        assert main(["stats", str(path)]) == 2
        err = capsys.readouterr().err.strip()
        assert err.startswith("can-trace: error:") and "\n" not in err
        assert f"{path} is not a CAN trace: no frame in it" in err
    empty_log = tmp_path / "empty.log"
    empty_log.write_text("")
    no_frames = write_can_frames(tmp_path / "trace.mf4", np.empty(0, CAN_FRAME_DTYPE),
                                 np.empty(0), None, "vcan0")
    for path in (empty_log, no_frames):
        assert main(["stats", str(path)]) == 0
        assert capsys.readouterr().out.startswith("0 frames, 0 IDs")
