"""E2E protection: CRC-8 SAE J1850 against its check value, counter classification."""

from __future__ import annotations

import pytest
from hypothesis import given
from hypothesis import strategies as st

from can_protocol.e2e import E2EChecker, E2EStatus, crc8_j1850, e2e_crc, next_counter


def _crc8_bitwise(data: bytes) -> int:
    """Reference: bit-by-bit MSB-first CRC-8, poly 0x1D, init 0xFF, xor-out 0xFF."""
    crc = 0xFF
    for byte in data:
        for bit in range(7, -1, -1):
            top = (crc >> 7) & 1
            crc = (crc << 1) & 0xFF
            if top ^ ((byte >> bit) & 1):
                crc ^= 0x1D
    return crc ^ 0xFF


def test_crc8_j1850_check_value() -> None:
    # The catalogued check value of CRC-8/SAE-J1850.
    assert crc8_j1850(b"123456789") == 0x4B


def test_crc8_autosar_examples() -> None:
    # AUTOSAR SWS CRC Library, Crc_CalculateCRC8 example results.
    assert crc8_j1850(bytes([0x00, 0x00, 0x00, 0x00])) == 0x59
    assert crc8_j1850(bytes([0xF2, 0x01, 0x83])) == 0x37
    assert crc8_j1850(bytes([0xFF, 0xFF, 0xFF, 0xFF])) == 0x74


@given(st.binary(max_size=16))
def test_table_crc_equals_bitwise(data: bytes) -> None:
    assert crc8_j1850(data) == _crc8_bitwise(data)


@given(st.integers(0, 0x7FF), st.binary(min_size=8, max_size=8), st.integers(0, 7))
def test_e2e_crc_covers_id_and_payload_without_crc_byte(
    can_id: int, payload: bytes, crc_byte: int
) -> None:
    rest = bytes(b for i, b in enumerate(payload) if i != crc_byte)
    expected = _crc8_bitwise(bytes([can_id & 0xFF, can_id >> 8]) + rest)
    assert e2e_crc(can_id, payload, crc_byte) == expected
    # the CRC byte's own content does not matter
    other = bytearray(payload)
    other[crc_byte] ^= 0xA5
    assert e2e_crc(can_id, bytes(other), crc_byte) == expected


def test_counter_wraps() -> None:
    assert next_counter(14) == 15
    assert next_counter(15) == 0


def test_checker_sequence_ok_repeated_lost_crc() -> None:
    chk = E2EChecker(timeout=0.05, max_delta=15)  # permissive: any step is a loss
    assert chk.check(14, True, 0.0) is E2EStatus.OK  # first frame
    assert chk.check(15, True, 0.001) is E2EStatus.OK
    assert chk.check(0, True, 0.002) is E2EStatus.OK  # wrap
    assert chk.check(0, True, 0.003) is E2EStatus.REPEATED
    assert chk.check(4, True, 0.004) is E2EStatus.LOST
    assert chk.lost_in_last == 3
    assert chk.check(5, False, 0.005) is E2EStatus.WRONG_CRC
    # a bad CRC does not advance the counter state: 5 is the next good one
    assert chk.check(5, True, 0.006) is E2EStatus.OK
    assert chk.check(2, True, 0.007) is E2EStatus.LOST  # 5 -> 2: 12 lost across the wrap
    assert chk.lost_in_last == 12
    c = chk.counts
    assert (c["rx"], c["ok"], c["repeated"], c["wrong_crc"]) == (8, 4, 1, 1)
    assert (c["lost_events"], c["lost_frames"]) == (2, 15)


def test_checker_stale_counted_once_per_outage() -> None:
    chk = E2EChecker(timeout=0.02)
    chk.check(0, True, 1.000)
    assert chk.poll(1.015) is E2EStatus.OK
    assert chk.poll(1.021) is E2EStatus.STALE
    assert chk.poll(1.050) is E2EStatus.STALE
    assert chk.counts["stale"] == 1
    # bad or repeated frames do not refresh
    chk.check(0, True, 1.060)
    assert chk.poll(1.061) is E2EStatus.STALE
    chk.check(1, False, 1.062)
    assert chk.poll(1.063) is E2EStatus.STALE
    chk.check(1, True, 1.070)
    assert chk.poll(1.071) is E2EStatus.OK
    assert chk.poll(1.100) is E2EStatus.STALE
    assert chk.counts["stale"] == 2


@pytest.mark.parametrize("status", list(E2EStatus))
def test_usable_only_ok_lost_and_resync(status: E2EStatus) -> None:
    assert status.usable == (status in (E2EStatus.OK, E2EStatus.LOST, E2EStatus.RESYNC))


def test_strict_checker_max_delta_and_resync_after_a_restart() -> None:
    chk = E2EChecker(timeout=0.05, max_delta=3, resync_frames=3)
    assert chk.check(0, True, 0.0) is E2EStatus.OK
    assert chk.check(3, True, 0.001) is E2EStatus.LOST and chk.lost_in_last == 2
    assert chk.check(10, True, 0.002) is E2EStatus.WRONG_SEQUENCE  # +7: not usable
    assert chk.last_counter == 3
    # a usable frame of the old sequence between breaks the new one's run
    assert chk.check(11, True, 0.003) is E2EStatus.WRONG_SEQUENCE
    assert chk.check(4, True, 0.004) is E2EStatus.OK
    # three frames in a row of a new sequence while the old one is alive: a second sender,
    # never followed (the old sequence's last usable frame came 1..3 ms before)
    assert chk.check(9, True, 0.005) is E2EStatus.WRONG_SEQUENCE
    assert chk.check(10, True, 0.006) is E2EStatus.WRONG_SEQUENCE
    assert chk.check(11, True, 0.007) is E2EStatus.WRONG_SEQUENCE
    assert chk.last_counter == 4
    # a sender that restarted (silent for longer than the timeout, then 9, 10, 11 ...):
    # followed after 3 frames in a row
    assert chk.check(9, True, 0.060) is E2EStatus.WRONG_SEQUENCE
    assert chk.check(10, True, 0.061) is E2EStatus.WRONG_SEQUENCE
    assert chk.check(11, True, 0.062) is E2EStatus.RESYNC
    assert chk.check(12, True, 0.063) is E2EStatus.OK
    c = chk.counts
    assert (c["wrong_sequence"], c["resyncs"], c["lost_frames"]) == (7, 1, 2)


def test_without_commit_nothing_moves_until_accepted() -> None:
    chk = E2EChecker(timeout=0.05)
    assert chk.check(5, True, 0.0, commit=False) is E2EStatus.OK
    assert chk.last_counter is None and chk.last_valid_time is None
    chk.accept(5, 0.0)
    assert chk.check(6, True, 0.001, commit=False) is E2EStatus.OK
    assert chk.check(6, True, 0.001, commit=False) is E2EStatus.OK  # still judged against 5
    assert chk.counts["ok"] == 3 and chk.last_counter == 5


def test_wrong_length_counted_apart() -> None:
    chk = E2EChecker()
    assert chk.wrong_length() is E2EStatus.WRONG_LENGTH
    assert (chk.counts["rx"], chk.counts["wrong_length"], chk.counts["wrong_crc"]) == (1, 1, 0)
