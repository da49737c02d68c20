"""Fixtures for the QEMU guest tests (real SocketCAN on ``vcan0``, see qemu_guest.py).

When no guest can be booted the tests skip LOUDLY (a warning, a banner on stderr and a red
section at the end of the pytest run). With ``SUSPENSION_HIL_REQUIRE_GUEST=1`` (meant for
CI) they fail instead, so a missing QEMU can never pass unnoticed.
"""

from __future__ import annotations

import os
import sys
import warnings

import pytest
from qemu_guest import (
    GuestImage,
    GuestUnavailable,
    default_cache_dir,
    ensure_guest_image,
    qemu_available,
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


def pytest_terminal_summary(terminalreporter, exitstatus, config) -> None:
    if _unavailable:
        terminalreporter.section("QEMU GUEST TESTS DID NOT RUN", sep="!", red=True, bold=True)
        for msg in _unavailable:
            terminalreporter.write_line(msg, red=True, bold=True)
