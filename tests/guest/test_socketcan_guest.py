"""Real SocketCAN, proven in a QEMU guest (the host kernel may have no CAN at all).

The guest runs this machine's own interpreter (``sys.executable``) and repo over 9p; the
kernel's ``vcan0`` carries the frames and ``candump -L`` records them. The host then reads
candump's log with python-can's own reader and checks it against the expected frames,
which are restated here independently of the guest payload.
"""

from __future__ import annotations

import json
import statistics
import sys
from pathlib import Path

import can
import pytest
from qemu_guest import (
    REPO_ROOT,
    GuestError,
    GuestRunError,
    project_command,
)

PAYLOAD = Path(__file__).with_name("can_echo_payload.py")
COUNT = 200


def expected_request(i: int) -> tuple[int, bool, bytes]:
    """(ID, extended, data) of request ``i``: the payload's documented wire format."""
    ext = i % 3 == 2
    return ((0x1A000000 | i) if ext else 0x100 + i % 256, ext,
            bytes((i + 7 * k) % 256 for k in range(i % 9)))


def expected_answer(i: int) -> tuple[int, bool, bytes]:
    arb, ext, data = expected_request(i)
    return arb ^ 0x400, ext, bytes(255 - b for b in data)


def as_tuple(frame: dict) -> tuple[int, bool, bytes]:
    return frame["id"], frame["ext"], bytes.fromhex(frame["data"])


@pytest.mark.guest
@pytest.mark.timeout(1200)  # the image, its boot and the script (300 s)
@pytest.mark.slow
def test_two_processes_ping_pong_over_vcan0(guest_project, record_property):
    role = [sys.executable, str(PAYLOAD)]
    common = ["--count", str(COUNT), "--ready", "/run/ready"]
    result = guest_project(
        [*role, "send", *common, "--report", "/run/out/sender.json"], timeout_s=300,
        background=[[*role, "respond", *common, "--report", "/run/out/responder.json"]],
    ).check()
    sender = json.loads((result.out_dir / "sender.json").read_text())
    responder = json.loads((result.out_dir / "responder.json").read_text())
    assert result.background_status(0) == 0, result.console

    # Both ends really used the kernel's SocketCAN on vcan0.
    for report in (sender, responder):
        assert report["interface"] == "SocketcanBus"
        assert "vcan0" in report["channel"]

    requests = [expected_request(i) for i in range(COUNT)]
    answers = [expected_answer(i) for i in range(COUNT)]
    assert [as_tuple(f) for f in sender["sent"]] == requests
    assert [as_tuple(f) for f in responder["received"]] == requests
    assert [as_tuple(f) for f in sender["answers"]] == answers

    # candump saw every frame on the wire, strictly alternating request / answer. Its file
    # is in socket-arrival order, which on an SMP guest may swap a request and its answer
    # (seen); the kernel's timestamps give the wire order.
    logged = sorted(can.LogReader(result.candump_log), key=lambda m: m.timestamp)
    assert all(a.equals(b) for a, b in zip(logged, result.candump_frames(), strict=True))
    assert len(logged) == len(sender["sent"]) + len(sender["answers"]) == 2 * COUNT
    assert {m.channel for m in logged} == {"vcan0"}
    wire = [(m.arbitration_id, m.is_extended_id, bytes(m.data)) for m in logged]
    assert wire[0::2] == requests
    assert wire[1::2] == answers

    # Each round trip the sender timed brackets the kernel's request -> answer interval.
    gaps = [a.timestamp - r.timestamp for r, a in zip(logged[0::2], logged[1::2], strict=True)]
    rtts = sender["rtt_s"]
    assert len(rtts) == COUNT
    assert all(0 < g <= rtt + 5e-6 for g, rtt in zip(gaps, rtts, strict=True))
    rtt_median = statistics.median(rtts)
    assert rtt_median == pytest.approx(sender["rtt_median_s"])
    record_property("guest_rtt_median_s", rtt_median)
    record_property("guest_responder_turnaround_median_s", statistics.median(gaps))
    record_property("guest_boot_s", result.boot_s)
    record_property("guest_wall_s", result.wall_s)
    print(f"guest: boot {result.boot_s:.2f} s, whole run {result.wall_s:.2f} s, "
          f"python-can round trip median {rtt_median * 1e3:.3f} ms, "
          f"responder turnaround median {statistics.median(gaps) * 1e3:.3f} ms")


@pytest.mark.guest
@pytest.mark.timeout(1200)  # the image, its boot and the script (300 s)
def test_guest_reports_exit_status_console_and_trace(guest_script):
    script = "echo marker-from-guest\ncansend vcan0 1AB#C0FFEE\necho kept > kept.txt\nexit 3\n"
    result = guest_script(script, timeout_s=120)
    assert result.exit_status == 3
    assert not result.timed_out and result.setup_error is None
    assert "marker-from-guest" in result.console
    assert (result.out_dir / "kept.txt").read_text() == "kept\n"
    (frame,) = list(can.LogReader(result.candump_log))
    assert (frame.arbitration_id, bytes(frame.data)) == (0x1AB, b"\xc0\xff\xee")
    with pytest.raises(GuestRunError, match="exit status 3"):
        result.check()


def test_project_command_runs_console_scripts_from_the_repo():
    tomllib = pytest.importorskip("tomllib")
    scripts = tomllib.loads((REPO_ROOT / "pyproject.toml").read_text())["project"]["scripts"]
    for name, target in scripts.items():
        module, func = target.split(":")
        argv = project_command(name, "--rate", "200")
        assert argv[:2] == [sys.executable, "-c"]
        assert f"from {module} import {func} as _m" in argv[2]
        assert argv[3:] == ["--rate", "200"]
    with pytest.raises(GuestError, match="not in"):
        project_command("no-such-tool")


@pytest.mark.guest
@pytest.mark.timeout(1200)  # the image, its boot and the script (300 s)
def test_image_kernel_boots_directly_and_busybox_is_static(guest_image):
    import qemu_guest

    manifest = json.loads((guest_image.kernel.parent / "manifest.json").read_text())
    head = guest_image.kernel.read_bytes()[:4]
    assert manifest["pvh_elf"] == (head == b"\x7fELF")
    if manifest["pvh_elf"]:
        assert qemu_guest._has_pvh_note(guest_image.kernel.read_bytes())
    assert not qemu_guest._has_pvh_note(Path(sys.executable).resolve().read_bytes())
    assert qemu_guest._find_busybox() is not None
    assert not qemu_guest._elf_is_static(Path(sys.executable).resolve())
    assert guest_image.modules[-1] == "vcan" and "can-raw" in guest_image.modules
    assert guest_image.modules.index("can-dev") < guest_image.modules.index("vcan")
    assert guest_image.modules.index("9pnet") < guest_image.modules.index("9p")
