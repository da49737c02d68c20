"""SecOC: AES-128 CMAC (RFC 4493 vectors), the frame layout, freshness rules, key files."""

from __future__ import annotations

import can
import cantools
import pytest
from cryptography.hazmat.primitives import cmac
from cryptography.hazmat.primitives.ciphers import algorithms

from can_protocol import FrameCodec, load_database
from can_protocol.secoc import (
    SECURED_LENGTH,
    SecOc,
    SecOcKeyError,
    SecOcStatus,
    load_key,
    parse_key,
    secured_database,
)

KEY = bytes.fromhex("2b7e151628aed2a6abf7158809cf4f3c")  # the key of RFC 4493's examples
T0 = 1_800_000_000_000_000  # us since the epoch, a clock in 2027


class Clock:
    def __init__(self, us: int = T0) -> None:
        self.us = us

    def __call__(self) -> int:
        return self.us


def _cmac(key: bytes, data: bytes) -> bytes:
    c = cmac.CMAC(algorithms.AES(key))
    c.update(data)
    return c.finalize()


@pytest.mark.parametrize("message, tag", [
    ("", "bb1d6929e95937287fa37d129b756746"),
    ("6bc1bee22e409f96e93d7e117393172a", "070a16b46b4d4144f79bdd9dd04a287c"),
    ("6bc1bee22e409f96e93d7e117393172aae2d8a571e03ac9c9eb76fac45af8e5130c81c46a35ce411",
     "dfa66747de9ae63030ca32611497c827"),
])
def test_the_cmac_primitive_gives_rfc_4493_tags(message: str, tag: str) -> None:
    assert _cmac(KEY, bytes.fromhex(message)).hex() == tag


def _sensors() -> can.Message:
    return FrameCodec().encode("Sensors", {"body_acc": 1.5, "wheel_acc": -20.0,
                                           "susp_defl": 0.01})


def test_secured_frame_layout_is_the_documented_one() -> None:
    sender = SecOc(KEY, clock_us=Clock())
    plain = _sensors()
    secured = sender.secure(plain)
    assert secured.is_fd and secured.bitrate_switch and len(secured.data) == SECURED_LENGTH
    data = bytes(secured.data)
    assert data[:8] == bytes(plain.data)  # the authentic frame, E2E inside, unchanged
    fv = T0  # the first FV of an ID is the sender's clock in us
    assert int.from_bytes(data[8:12], "little") == fv % 2**32
    mac_input = (0x110).to_bytes(2, "big") + data[:8] + fv.to_bytes(8, "big")
    assert data[12:] == _cmac(KEY, mac_input)[:8]


def test_verify_accepts_once_and_refuses_replays_tampering_and_strangers() -> None:
    clock = Clock()
    sender, receiver = SecOc(KEY, clock_us=clock), SecOc(KEY, clock_us=clock)
    first, second = sender.secure(_sensors()), sender.secure(_sensors())  # same clock tick
    got = receiver.verify(first)
    assert got.status is SecOcStatus.AUTHENTIC
    assert bytes(got.authentic.data) == bytes(first.data[:8]) and not got.authentic.is_fd
    assert receiver.verify(second).status is SecOcStatus.AUTHENTIC  # FV + 1, same us
    assert receiver.verify(first).status is SecOcStatus.REPLAYED
    for i in range(SECURED_LENGTH):  # any changed byte: the MAC no longer verifies
        bad = bytearray(sender.secure(_sensors()).data)
        bad[i] ^= 0x01
        msg = can.Message(arbitration_id=0x110, is_extended_id=False, data=bad, is_fd=True)
        assert receiver.verify(msg).status is SecOcStatus.BAD_MAC, i
    moved = sender.secure(_sensors())
    moved.arbitration_id = 0x100  # the ID is part of the MAC
    assert receiver.verify(moved).status is SecOcStatus.BAD_MAC
    stranger = SecOc(bytes(16), clock_us=clock).secure(_sensors())
    assert receiver.verify(stranger).status is SecOcStatus.BAD_MAC
    assert receiver.verify(_sensors()).status is SecOcStatus.NOT_SECURED
    c = receiver.counts
    assert (c["authentic"], c["replayed"], c["bad_mac"], c["not_secured"]) == (2, 1, 22, 1)


def test_freshness_window_and_a_restarted_sender() -> None:
    clock = Clock()
    sender = SecOc(KEY, window_s=1.0, clock_us=clock)
    recorded = sender.secure(_sensors())
    clock.us += 2_000_000  # 2 s later a receiver that has just started hears the recording
    fresh_receiver = SecOc(KEY, window_s=1.0, clock_us=clock)
    assert fresh_receiver.verify(recorded).status is SecOcStatus.UNTIMELY
    restarted = SecOc(KEY, window_s=1.0, clock_us=clock)  # a new sender process
    assert fresh_receiver.verify(restarted.secure(_sensors())).status is SecOcStatus.AUTHENTIC


def test_the_full_fv_is_rebuilt_across_the_wrap_of_its_low_32_bits() -> None:
    wrap = (T0 // 2**32 + 1) * 2**32
    clock = Clock(wrap - 10)  # the sender just before the low bits wrap
    sender = SecOc(KEY, clock_us=clock)
    msg = sender.secure(_sensors())
    clock.us = wrap + 20  # the receiver just after: 30 us apart, low bits far apart
    assert SecOc(KEY, clock_us=clock).verify(msg).status is SecOcStatus.AUTHENTIC


@pytest.mark.parametrize("text", ["00" * 15, "00" * 17, "zz" * 16, "00" * 16 + "\n" + "11" * 16,
                                  "", "0x" + "00" * 15])
def test_bad_keys_are_one_line_errors(text: str) -> None:
    with pytest.raises(SecOcKeyError) as info:
        parse_key(text)
    assert "32 hex digits on one line" in str(info.value) and "\n" not in str(info.value)


def test_key_files(tmp_path) -> None:
    path = tmp_path / "key.hex"
    path.write_text("  2B7E151628AED2A6ABF7158809CF4F3C \n")
    path.chmod(0o600)
    assert load_key(path) == KEY
    with pytest.raises(SecOcKeyError, match="cannot read the SecOC key file"):
        load_key(tmp_path / "missing.hex")


def test_secured_database_decodes_the_frame_and_its_fields() -> None:
    db = secured_database(load_database())
    msg = db.get_message_by_name("Sensors")
    assert msg.is_fd and msg.length == SECURED_LENGTH and msg.frame_id == 0x110
    secured = SecOc(KEY, clock_us=Clock()).secure(_sensors())
    values = db.decode_message(0x110, bytes(secured.data))
    assert values["body_acc"] == pytest.approx(1.5) and values["wheel_acc"] == pytest.approx(-20)
    assert values["secoc_fv"] == T0 % 2**32
    assert values["secoc_mac"] == int.from_bytes(bytes(secured.data[12:]), "little")
    # it survives being written as DBC text and read back (what `can-trace secoc-dbc` writes)
    again = cantools.database.load_string(db.as_dbc_string(), "dbc", strict=True)
    assert again.get_message_by_name("CurrentCommand").is_fd
