"""Fixtures for the QEMU guest tests (real SocketCAN on ``vcan0``, see qemu_guest.py).

When no guest can be booted the tests skip LOUDLY (a warning, a banner on stderr and a red
section at the end of the pytest run). With ``SUSPENSION_HIL_REQUIRE_GUEST=1`` (meant for
CI) they fail instead, so a missing QEMU can never pass unnoticed.
"""

from __future__ import annotations

import os
import sys
import warnings
from collections.abc import Callable, Sequence
from pathlib import Path

import pytest
from qemu_guest import (
    GuestImage,
    GuestResult,
    GuestUnavailable,
    default_cache_dir,
    ensure_guest_image,
    qemu_available,
    run_in_guest,
    run_project_command_in_guest,
)

REQUIRE_ENV = "SUSPENSION_HIL_REQUIRE_GUEST"
_unavailable: list[str] = []


def guest_unavailable(reason: str) -> None:
    """Skip (or, under ``SUSPENSION_HIL_REQUIRE_GUEST=1``, fail) with a loud reason."""
    msg = f"REAL SOCKETCAN NOT TESTED - no QEMU guest: {reason}"
    if msg not in _unavailable:
        _unavailable.append(msg)
        print(f"\n{'!' * 8} {msg}", file=sys.__stderr__, flush=True)
        warnings.warn(msg, stacklevel=2)
    if os.environ.get(REQUIRE_ENV) == "1":
        pytest.fail(f"{msg} ({REQUIRE_ENV}=1)")
    pytest.skip(msg)


@pytest.fixture(scope="session")
def guest_image() -> GuestImage:
    """The cached guest kernel + initramfs (built on first use: ~10 s and a 70 MB download)."""
    ok, why = qemu_available()
    if not ok:
        guest_unavailable(why)
    try:
        image = ensure_guest_image(default_cache_dir())
    except GuestUnavailable as exc:
        guest_unavailable(str(exc))
    if image.build_s:
        print(f"guest image built in {image.build_s:.1f} s: {image.kernel.parent}")
    return image


@pytest.fixture
def guest_project(guest_image: GuestImage, tmp_path: Path) -> Callable[..., GuestResult]:
    """``run(cmd, **options) -> GuestResult``: a project command on vcan0 in the guest.

    A thin wrapper of :func:`qemu_guest.run_project_command_in_guest` bound to the cached
    image, with ``out_dir`` defaulting to ``tmp_path / "guest"`` (``/run/out`` in the guest)::

        def test_hil_run_on_socketcan(guest_project):
            result = guest_project(
                ["hil-run", "--interface", "socketcan", "--channel", "vcan0", "--rate", "100",
                 "--duration", "2", "--ecu", "external", "--out", "/run/out/run"],
                background=[["ecu-run", "--interface", "socketcan", "--channel", "vcan0"]],
                timeout_s=240).check()
            frames = result.candump_frames()
    """

    def run(cmd: Sequence[str], out_dir: Path | None = None, **options) -> GuestResult:
        return _booted(run_project_command_in_guest(cmd, out_dir or tmp_path / "guest",
                                                    image=guest_image, **options))

    return run


@pytest.fixture
def guest_script(guest_image: GuestImage, tmp_path: Path) -> Callable[..., GuestResult]:
    """``run(script, **options) -> GuestResult``: :func:`qemu_guest.run_in_guest` bound to
    the cached image, ``out_dir`` defaulting to ``tmp_path / "guest"``."""

    def run(script: str, out_dir: Path | None = None, **options) -> GuestResult:
        return _booted(run_in_guest(script, out_dir or tmp_path / "guest", image=guest_image,
                                    **options))

    return run


@pytest.fixture(scope="module")
def guest_script_once(guest_image: GuestImage,
                      tmp_path_factory: pytest.TempPathFactory) -> Callable[..., GuestResult]:
    """:func:`guest_script` for a whole module: one boot whose result several tests check."""

    def run(script: str, **options) -> GuestResult:
        out_dir = tmp_path_factory.mktemp("guest")
        return _booted(run_in_guest(script, out_dir, image=guest_image, **options))

    return run


def _booted(result: GuestResult) -> GuestResult:
    """Skip loudly when QEMU never got the guest to its wrapper (QEMU cannot run here)."""
    if result.boot_s is None:
        tail = " | ".join(result.console.strip().splitlines()[-5:])
        guest_unavailable(f"QEMU did not boot the guest (rc {result.qemu_returncode}, "
                          f"timed out: {result.timed_out}): {tail or 'no console output'}")
    return result


def pytest_terminal_summary(terminalreporter, exitstatus, config) -> None:
    if _unavailable:
        terminalreporter.section("QEMU GUEST TESTS DID NOT RUN", sep="!", red=True, bold=True)
        for msg in _unavailable:
            terminalreporter.write_line(msg, red=True, bold=True)
