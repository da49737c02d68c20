"""``ecu-run`` as a real separate process on python-can's udp_multicast bus.

The test plays the bench: it sends Sensors frames, checks the CurrentCommand answers, goes
silent and watches the failsafe come within the watchdog time, resumes, sees the recovery,
then stops the process with SIGTERM and checks its exit and summary.
"""

from __future__ import annotations

import json
import os
import queue
import random
import signal
import statistics
import subprocess
import sys
import threading
import time
from pathlib import Path

import can
import pytest

from can_protocol import ECU_STATES, EcuFault, FrameCodec
from can_protocol.transport import keep_on_loopback

ROOT = Path(__file__).resolve().parents[2]
WATCHDOG = 0.050  # s; generous against scheduling stalls of a loaded CI machine
SLACK = 0.030  # s, allowed lateness of the failsafe
FAILSAFE_A = 1.25
SAMPLE = {"body_acc": 0.5, "wheel_acc": -4.0, "susp_defl": 0.002}


SEND_TIMES: list[float] = []


def _max_gap(times: list[float]) -> float:
    return max((b - a for a, b in zip(times[:-1], times[1:], strict=True)), default=0.0)


def _reader(stream, lines: queue.Queue) -> None:
    for line in stream:
        lines.put(line.rstrip("\n"))
    lines.put(None)


def _wait_line(lines: queue.Queue, prefix: str, timeout: float) -> str:
    deadline = time.monotonic() + timeout
    while (left := deadline - time.monotonic()) > 0:
        try:
            line = lines.get(timeout=left)
        except queue.Empty:
            break
        if line is None:
            break
        if line.startswith(prefix):
            return line
    raise AssertionError(f"no line starting with {prefix!r} within {timeout} s")


@pytest.fixture
def group() -> tuple[str, int]:
    rnd = random.Random()
    return f"239.74.{rnd.randint(1, 254)}.{rnd.randint(1, 254)}", rnd.randint(20000, 60000)


def _collect(bus: can.BusABC, codec: FrameCodec, duration: float) -> list[tuple[float, object]]:
    """(receive time, Decoded) of the ECU's frames during ``duration`` seconds."""
    out = []
    end = time.perf_counter() + duration
    ecu_ids = {codec.frame_id("CurrentCommand"), codec.frame_id("EcuStatus")}
    while (left := end - time.perf_counter()) > 0:
        msg = bus.recv(timeout=left)
        if msg is not None and msg.arbitration_id in ecu_ids:
            out.append((time.perf_counter(), codec.decode(msg)))
    return out


UNANSWERED_S = 0.3  # s: a frame the ECU refused as stale (it fell behind) gets no answer


def _exchange(bus, codec, n: int, period: float = 0.002) -> tuple[list[float], list, int]:
    """Send n Sensors frames, each answered before the next. Returns the round-trip times [s],
    the EcuStatus frames seen meanwhile, and how many frames got no answer within
    ``UNANSWERED_S`` (the ECU answers no frame that waited longer than 8 of its ticks in its
    socket: the machine stalled it; the summary must count each as ``stale_input``)."""
    cmd_id, status_id = codec.frame_id("CurrentCommand"), codec.frame_id("EcuStatus")
    rtts, statuses, unanswered = [], [], 0
    for _ in range(n):
        SEND_TIMES.append(time.perf_counter())
        msg = codec.encode("Sensors", SAMPLE)
        counter = msg.data[1] & 0x0F
        t0 = time.perf_counter()
        bus.send(msg)
        dec = None
        while (left := t0 + UNANSWERED_S - time.perf_counter()) > 0:
            reply = bus.recv(timeout=left)
            if reply is None:
                break
            if reply.arbitration_id == status_id:
                statuses.append(codec.decode(reply))
            if reply.arbitration_id != cmd_id:
                continue
            got = codec.decode(reply)
            assert got.status.usable
            if got.values["sensor_counter"] == counter:
                dec = got
                break
        if dec is None:
            unanswered += 1
            continue
        rtts.append(time.perf_counter() - t0)
        assert dec.values["ecu_state"] == ECU_STATES["normal"]
        assert dec.values["current"] == 0.0  # ideal-damper core
        time.sleep(max(0.0, period - rtts[-1]))
    return rtts, statuses, unanswered


@pytest.mark.slow
def test_ecu_run_process_over_udp_multicast(tmp_path: Path, group: tuple[str, int]) -> None:
    address, port = group
    summary_file = tmp_path / "ecu_summary.json"
    env = dict(os.environ, PYTHONPATH=str(ROOT), PYTHONUNBUFFERED="1")
    cmd = [
        sys.executable, "-m", "ecu.cli",
        "--interface", "udp_multicast", "--channel", address, "--bus-kwargs", f"port={port}",
        "--controller", "passive", "--no-mr-model", "--rate", "500",
        "--watchdog-ms", str(WATCHDOG * 1000), "--failsafe-current", str(FAILSAFE_A),
        "--summary", str(summary_file),
    ]  # fmt: skip
    proc = subprocess.Popen(
        cmd, cwd=tmp_path, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )
    lines: queue.Queue = queue.Queue()
    threading.Thread(target=_reader, args=(proc.stdout, lines), daemon=True).start()
    bus = can.Bus(interface="udp_multicast", channel=address, port=port)
    keep_on_loopback(bus)  # as ecu-run and the bench do
    codec = FrameCodec()
    try:
        ready = _wait_line(lines, "ecu-run: ready on", 20.0)
        assert f"udp_multicast {address}" in ready

        # 1. every Sensors frame is answered with its counter echoed
        SEND_TIMES.clear()
        rtts, _, unanswered = _exchange(bus, codec, 100)
        # exact failsafe counts hold only if this process itself never stalled near the watchdog
        exact = _max_gap(SEND_TIMES) < 0.5 * WATCHDOG
        med, worst = 1e3 * statistics.median(rtts), 1e3 * max(rtts)
        print(f"round trip over udp_multicast: median {med:.3f} ms, max {worst:.3f} ms")

        # 2. silence: failsafe within the watchdog time, in commands and in EcuStatus
        t_last = time.perf_counter()
        frames = _collect(bus, codec, 0.25)
        fs_cmds = [
            (t, d) for t, d in frames
            if d.name == "CurrentCommand" and d.values["ecu_state"] == ECU_STATES["failsafe"]
        ]  # fmt: skip
        assert fs_cmds, "no failsafe command after the sensors stopped"
        first = fs_cmds[0][0] - t_last
        assert WATCHDOG * 0.8 <= first <= WATCHDOG + SLACK, f"failsafe after {first * 1e3:.1f} ms"
        assert all(d.values["current"] == pytest.approx(FAILSAFE_A, abs=1e-4) for _, d in fs_cmds)
        assert len(fs_cmds) >= 10  # periodic (every 10 ms over ~0.2 s)
        fs_status = [
            d for _, d in frames
            if d.name == "EcuStatus" and d.values["ecu_state"] == ECU_STATES["failsafe"]
        ]  # fmt: skip
        assert fs_status, "no EcuStatus in failsafe"
        assert fs_status[-1].values["fault_codes"] & EcuFault.SENSOR_TIMEOUT
        entries = fs_status[-1].values["failsafe_entries"]
        assert entries == 1 or (not exact and entries > 1)

        # 3. frames return: normal commands at once (checked in _exchange), EcuStatus normal
        SEND_TIMES.clear()
        _, statuses, late = _exchange(bus, codec, 100, period=0.0015)  # >= 0.15 s: >= 1 status
        unanswered += late
        exact = exact and _max_gap(SEND_TIMES) < 0.5 * WATCHDOG
        assert statuses, "no EcuStatus while frames flowed again"
        assert statuses[-1].values["ecu_state"] == ECU_STATES["normal"]
        assert not statuses[-1].values["fault_codes"] & EcuFault.SENSOR_TIMEOUT
        if exact:
            assert statuses[-1].values["failsafe_entries"] == entries
        # 4. SIGTERM: a last EcuStatus, one summary line, exit 0
        proc.send_signal(signal.SIGTERM)
        last = [d for _, d in _collect(bus, codec, 0.3) if d.name == "EcuStatus"]
        assert last and last[-1].status.usable
        assert proc.wait(timeout=10) == 0
        summary_line = _wait_line(lines, "ecu-run: ", 5.0)
        assert "sensor frames" in summary_line and "failsafe entries=" in summary_line
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        bus.shutdown()
    stderr = proc.stderr.read() if proc.stderr else ""
    assert "Traceback" not in stderr, stderr
    summary = json.loads(summary_file.read_text())
    stale = summary["rejected"]["by_message"].get("Sensors", {}).get("stale_input", 0)
    assert stale == unanswered and unanswered < 20, (stale, unanswered)
    assert summary["sensor_frames"] == 200 - stale
    assert {k: summary["e2e"][k] for k in ("wrong_crc", "repeated")} == {
        "wrong_crc": 0, "repeated": 0
    }  # fmt: skip
    assert summary["e2e"]["lost_frames"] <= stale  # a refused frame is lost to the sequence
    fs = summary["failsafe_entries"]
    assert summary["e2e"]["stale"] == fs and summary["failsafe_exits"] == fs
    assert fs == 1 or (not exact and fs > 1)
    if exact and stale == 0:  # the entry followed the sensors' silence: not a hold-up
        assert summary["failsafe_entries_held_up"] == 0
    assert summary["commands"] >= 200 - stale + 10
    # its own frames do not come back: the kernel drops them (can_protocol.transport)
    assert summary["ignored_frames"] == 0
    median = summary["turnaround_ms"]["median"]
    print(f"ecu turnaround in process: median {median:.3f} ms")
    assert median < 1.0


def _freeze_ecu(tmp_path: Path, group: tuple[str, int], sender_pauses: bool,
                watchdog_ms: int = 20) -> tuple[dict, list[float]]:
    """An ``ecu-run`` answering Sensors frames sent at 1 kHz for 0.3 s, its process stopped
    (SIGSTOP) from 0.1 to 0.14 s; with ``sender_pauses`` this process sends nothing from
    0.1 to 0.15 s (a pause of the whole machine, then 10 ms for the ECU to see it alone), and
    stops the ECU 2 ms into that silence, when the ECU waits. Returns the ECU's summary and
    the times of the frames sent [s]."""
    address, port = group
    summary_file = tmp_path / "ecu_summary.json"
    env = dict(os.environ, PYTHONPATH=str(ROOT), PYTHONUNBUFFERED="1")
    proc = subprocess.Popen(
        [sys.executable, "-m", "ecu.cli", "--interface", "udp_multicast", "--channel", address,
         "--bus-kwargs", f"port={port}", "--controller", "passive", "--no-mr-model",
         "--rate", "1000", "--watchdog-ms", str(watchdog_ms), "--summary", str(summary_file)],
        cwd=tmp_path, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    lines: queue.Queue = queue.Queue()
    threading.Thread(target=_reader, args=(proc.stdout, lines), daemon=True).start()
    bus = can.Bus(interface="udp_multicast", channel=address, port=port)
    keep_on_loopback(bus)
    codec = FrameCodec()
    sent: list[float] = []
    try:
        _wait_line(lines, "ecu-run: ready on", 20.0)
        _exchange(bus, codec, 50)
        start = time.perf_counter()
        for k in range(300):
            while time.perf_counter() < start + k * 0.001:
                pass
            if k == (102 if sender_pauses else 100):
                proc.send_signal(signal.SIGSTOP)
            elif k == 140:
                proc.send_signal(signal.SIGCONT)
            if not (sender_pauses and 100 <= k < 150):
                bus.send(codec.encode("Sensors", SAMPLE))
                sent.append(time.perf_counter())
            while bus.recv(timeout=0) is not None:
                pass
        proc.send_signal(signal.SIGTERM)
        assert proc.wait(timeout=10) == 0
    finally:
        if proc.poll() is None:
            proc.send_signal(signal.SIGCONT)
            proc.kill()
            proc.wait()
        bus.shutdown()
    return json.loads(summary_file.read_text()), sent


@pytest.mark.slow
def test_a_frozen_ecu_reads_the_frames_that_came_and_stays_out_of_failsafe(
        tmp_path: Path, group: tuple[str, int]) -> None:
    """Sensor frames keep coming at 1 kHz while the ECU process is stopped for 40 ms. Once it
    runs again it reads them before its watchdog decides: the oldest waited too long to be
    answered (refused as stale) but came in time, so the sensors were never silent and the
    ECU does not enter failsafe; it counts the hold-up. (The sensors' own silence, test 1,
    still trips it.)"""
    summary, sent = _freeze_ecu(tmp_path, group, sender_pauses=False)
    assert summary["held_up_max_ms"] >= 20.0  # a frame waited about the 40 ms in its socket
    assert summary["held_up"] >= 1
    assert summary["rejected"]["by_message"]["Sensors"]["stale_input"] >= 1
    if _max_gap(sent) < 0.010:  # this process itself sent every 1 ms: the sensors were alive
        assert summary["failsafe_entries"] == 0, summary
    assert summary["state"] == "normal"


@pytest.mark.slow
def test_an_ecu_paused_with_its_sensors_does_not_blame_them(tmp_path: Path,
                                                            group: tuple[str, int]) -> None:
    """The whole machine paused, as a VM's host does: the sender silent for 50 ms and the ECU
    stopped for 38 of them while it waited (watchdog 30 ms). Its wait ends about 33 to 38 ms
    late: it was not run, so its watchdog does not count that span, and 50 ms of silence with
    33 or more of them unseen is no sensor timeout: no failsafe entry, the pause counted in
    ``not_run``. (Counted in wall clock, the watchdog would have entered failsafe.)"""
    summary, sent = _freeze_ecu(tmp_path, group, sender_pauses=True, watchdog_ms=30)
    if not 0.050 <= _max_gap(sent) < 0.065:
        pytest.skip(f"this process was held up itself (its longest gap between frames "
                    f"{1e3 * _max_gap(sent):.1f} ms, 50 planned): nothing to judge")
    assert summary["not_run"]["count"] >= 1 and summary["not_run"]["max_ms"] >= 25.0, summary
    assert summary["held_up"] == 0  # nothing waited in its socket: nothing was sent
    assert summary["failsafe_entries"] == 0, summary
    assert summary["state"] == "normal"


@pytest.mark.realtime
def test_ecu_run_realtime_is_applied_to_the_process_and_recorded(tmp_path: Path,
                                                                 group: tuple[str, int]) -> None:
    """``--realtime 1``: the kernel's own record of the ECU process (sched_getscheduler of
    its pid) agrees with what ecu-run says it applied, on stderr and in --summary."""
    address, port = group
    summary_file = tmp_path / "ecu_summary.json"
    env = dict(os.environ, PYTHONPATH=str(ROOT), PYTHONUNBUFFERED="1")
    proc = subprocess.Popen(
        [sys.executable, "-m", "ecu.cli", "--interface", "udp_multicast", "--channel", address,
         "--bus-kwargs", f"port={port}", "--controller", "passive", "--no-mr-model",
         "--realtime", "1", "--summary", str(summary_file)],
        cwd=tmp_path, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    lines: queue.Queue = queue.Queue()
    threading.Thread(target=_reader, args=(proc.stdout, lines), daemon=True).start()
    try:
        _wait_line(lines, "ecu-run: ready on", 20.0)
        policy = os.sched_getscheduler(proc.pid)
        priority = os.sched_getparam(proc.pid).sched_priority
        proc.send_signal(signal.SIGTERM)
        assert proc.wait(timeout=10) == 0
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    options = json.loads(summary_file.read_text())["options"]
    notes = options["realtime_notes"]
    assert options["realtime_priority"] == 1
    assert [f"ecu-run: real time: {n}" for n in notes] == proc.stderr.read().splitlines()
    if "SCHED_FIFO priority 1" in notes:
        assert (policy, priority) == (os.SCHED_FIFO, 1)
    else:  # not permitted here: it says so, and the process is not SCHED_FIFO
        assert any(n.startswith("SCHED_FIFO not permitted") for n in notes), notes
        assert policy != os.SCHED_FIFO
    # the help's default with --realtime: 15 % of the 1 ms period, at most 100 us
    assert options["receive_spin_s"] == pytest.approx(100e-6, rel=1e-12)
