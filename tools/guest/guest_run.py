#!/usr/bin/env python3
"""Run a command on real SocketCAN (vcan0) in the QEMU guest, by hand.

Examples (from the repo root)::

    python tools/guest/guest_run.py --check
    python tools/guest/guest_run.py --out /tmp/g -- cansend vcan0 123#DEADBEEF
    python tools/guest/guest_run.py --out /tmp/g --timeout 300 \\
        --bg "ecu-run --interface socketcan --channel vcan0" \\
        -- hil-run --interface socketcan --channel vcan0 --rate 200 --duration 2 \\
           --out /run/out/run

Project console scripts (``hil-run``, ``ecu-run``, ...) run from this checkout with this
interpreter. ``--out`` is mounted at ``/run/out`` in the guest and receives candump.log.
The harness itself is ``tests/guest/qemu_guest.py``.
"""

from __future__ import annotations

import argparse
import shlex
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "tests" / "guest"))

import qemu_guest  # noqa: E402


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, help="host results folder (default: a new temp dir)")
    ap.add_argument("--timeout", type=float, default=120.0, help="QEMU time limit [s]")
    ap.add_argument("--bg", action="append", default=[], metavar="CMD",
                    help="a background command (shell words), started first; repeatable")
    ap.add_argument("--settle", type=float, default=0.0,
                    help="extra wait after the background commands opened vcan0 [s]")
    ap.add_argument("--no-wait", action="store_true",
                    help="start the command without waiting for the background ones to open "
                         "vcan0 (when the command waits for its peers itself)")
    ap.add_argument("--check", action="store_true",
                    help="only say whether a guest can run here, and build the image")
    ap.add_argument("cmd", nargs=argparse.REMAINDER, help="the command (after --)")
    a = ap.parse_args(argv)
    ok, why = qemu_guest.qemu_available()
    if not ok:
        print(f"error: no QEMU guest here: {why}", file=sys.stderr)
        return 2
    try:
        image = qemu_guest.ensure_guest_image()
    except qemu_guest.GuestError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    if a.check:
        print(f"ok: {why}; image {image.kernel.parent} (kernel {image.kernel_version})")
        return 0
    cmd = a.cmd[1:] if a.cmd[:1] == ["--"] else a.cmd
    if not cmd:
        ap.error("no command given (put it after --)")
    out = a.out or Path(tempfile.mkdtemp(prefix="guest-run-"))
    result = qemu_guest.run_project_command_in_guest(
        cmd, out, a.timeout, background=[shlex.split(b) for b in a.bg], settle_s=a.settle,
        wait_for_can=not a.no_wait, image=image)
    sys.stdout.write(result.console)
    boot = f"{result.boot_s:.2f} s" if result.boot_s is not None else "n/a"
    print(f"\n--- exit status {result.exit_status}, boot {boot}, whole run "
          f"{result.wall_s:.2f} s, results in {out}", file=sys.stderr)
    if result.setup_error:
        print(f"error: guest setup failed: {result.setup_error}", file=sys.stderr)
    if result.exit_status is None:
        return 3
    return result.exit_status


if __name__ == "__main__":
    sys.exit(main())
