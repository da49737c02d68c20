"""A second sender on an ID, from synthetic frame streams: the marks, the conflict, the trust
that comes back, and what a genuine stream (losses, a restart) never looks like."""

from __future__ import annotations

import pytest

from can_protocol import FrameCodec
from can_protocol.e2e import E2EChecker, E2EStatus, next_counter
from can_protocol.intrusion import BURST_FRAMES, TRUST_AFTER, Mark, SenderWatch

CYCLE = 0.001  # s


class Receiver:
    """One message as a node receives it: E2E (judged, then accepted when used) and the
    watch; ``used`` lists the data of the frames it acted on."""

    def __init__(self, linked: dict | None = None) -> None:
        self.e2e = E2EChecker(timeout=0.02)
        self.watch = SenderWatch({"Cmd": CYCLE, "Own": CYCLE}, linked or {})
        self.used: list[bytes] = []

    def rx(self, counter: int, data: bytes, t: float) -> E2EStatus:
        status = self.e2e.check(counter, True, t, commit=False)
        trusted = self.watch.frame("Cmd", t, status, counter, data)
        if status.usable:
            self.e2e.accept(counter, t)
            self.watch.accepted("Cmd", counter)
            if trusted:
                self.used.append(data)
        return status


def _genuine(k: int) -> bytes:
    return b"G" + k.to_bytes(4, "little")  # every genuine frame's data differs


def _play(rx: Receiver, n: int, t0: float = 0.0, k0: int = 0) -> float:
    for k in range(k0, k0 + n):
        rx.rx(k % 16, _genuine(k), t0 + (k - k0) * CYCLE)
    return t0 + n * CYCLE


def test_a_clean_stream_leaves_no_mark() -> None:
    rx = Receiver()
    _play(rx, 2000)
    assert not rx.watch.seen() and rx.watch.trusted("Cmd") and len(rx.used) == 2000
    assert rx.watch.burst_max()["Cmd"] == pytest.approx(1.0)


def test_losses_and_a_restart_of_the_one_sender_leave_no_mark() -> None:
    rx = Receiver()
    t = _play(rx, 100)
    # two frames lost (LOST), then six lost (a counter jump, refused): the one sender's
    # counter comes round to the old sequence's within 16 frames, and that is no second
    # sequence
    for k in list(range(102, 140)) + list(range(146, 400)):
        rx.rx(k % 16, _genuine(k), t + (k - 100) * CYCLE)
    assert rx.e2e.counts["wrong_sequence"] == 16 - 7 and rx.e2e.counts["resyncs"] == 0
    # a sender that restarted after a silence, its counter from 0
    t = t + 400 * CYCLE + 0.5
    for k in range(50):
        rx.rx(k % 16, _genuine(1000 + k), t + k * CYCLE)
    assert not rx.watch.seen() and rx.watch.trusted("Cmd")
    assert rx.used[-1] == _genuine(1049)


def test_a_late_frame_of_the_one_sender_is_no_second_sequence() -> None:
    rx = Receiver()
    t = _play(rx, 40)
    # frame 35 held back 5 cycles (a delay fault, a reordering): 5 behind, refused by E2E
    assert rx.rx(35 % 16, _genuine(35), t) is E2EStatus.WRONG_SEQUENCE
    _play(rx, 40, t + CYCLE, k0=40)
    assert not rx.watch.seen() and rx.watch.trusted("Cmd")


def test_a_burst_in_its_own_sequence_is_interleaving_and_never_followed() -> None:
    rx = Receiver()
    t = _play(rx, 40)
    last = 39 % 16
    # three forged frames, the counter 8 ahead and in sequence among themselves, at once
    for i in range(3):
        assert rx.rx((last + 8 + i) % 16, b"F" * 5, t + i * 1e-5) is E2EStatus.WRONG_SEQUENCE
    # the genuine sequence goes on: two sequences on one ID
    rx.rx(40 % 16, _genuine(40), t + CYCLE)
    report = rx.watch.report()["Cmd"]
    assert report["marks"]["interleaved"]["count"] == 3
    assert report["marks"]["interleaved"]["first_s"] == pytest.approx(t + CYCLE)
    assert not rx.watch.trusted("Cmd") and b"F" * 5 not in rx.used
    # trust comes back after TRUST_AFTER usable frames in a row, the last of them used
    n_used = len(rx.used)
    _play(rx, TRUST_AFTER, t + 2 * CYCLE, k0=41)
    assert rx.watch.trusted("Cmd") and len(rx.used) == n_used + 1
    report = rx.watch.report()["Cmd"]
    assert report["entries"] == 1 and report["refused"] == TRUST_AFTER
    assert report["untrusted_ms"] == pytest.approx(1e3 * TRUST_AFTER * CYCLE, abs=1e-6)


def test_a_burst_repeated_keeps_the_id_untrusted_while_it_lasts() -> None:
    rx = Receiver()
    t = _play(rx, 40)
    for burst in range(10):  # a burst every 20 cycles, 8 ahead of the genuine counter
        for i in range(3):
            rx.rx((40 + 20 * burst - 1 + 8 + i) % 16, b"F" * 5, t + i * 1e-5)
        t = _play(rx, 20, t + CYCLE, k0=40 + 20 * burst)
    assert not rx.watch.trusted("Cmd")
    assert rx.watch.report()["Cmd"]["entries"] == 1
    assert all(d.startswith(b"G") for d in rx.used) and len(rx.used) == 40


def test_a_repeated_counter_with_other_data_is_a_duplicate_a_true_repeat_is_not() -> None:
    rx = Receiver()
    t = _play(rx, 20)
    assert rx.rx(19 % 16, _genuine(19), t) is E2EStatus.REPEATED  # the same bytes again
    assert not rx.watch.seen()
    assert rx.rx(19 % 16, b"F" * 5, t + 1e-4) is E2EStatus.REPEATED  # another sender
    assert rx.watch.report()["Cmd"]["marks"] == {
        "duplicate_counter": {"count": 1, "first_s": pytest.approx(t + 1e-4),
                              "last_s": pytest.approx(t + 1e-4)}}
    assert not rx.watch.trusted("Cmd")


def test_a_race_at_the_next_counter_is_seen_when_the_genuine_frame_comes() -> None:
    rx = Receiver()
    t = _play(rx, 20)
    # the forger is first with the next counter: E2E cannot tell, the node takes it ...
    assert rx.rx(20 % 16, b"F" * 5, t) is E2EStatus.OK and rx.used[-1] == b"F" * 5
    # ... and the genuine frame with the same counter shows the second sender
    assert rx.rx(20 % 16, _genuine(20), t + 2e-4) is E2EStatus.REPEATED
    assert not rx.watch.trusted("Cmd")
    for k in range(21, 40):  # every further race is refused: the ID stays untrusted
        rx.rx(k % 16, b"F" * 5, t + (k - 20) * CYCLE)
        rx.rx(k % 16, _genuine(k), t + (k - 20) * CYCLE + 2e-4)
    assert rx.used.count(b"F" * 5) == 1
    assert rx.watch.report()["Cmd"]["marks"]["duplicate_counter"]["count"] == 20


def test_frames_faster_than_the_cycle_are_too_fast() -> None:
    rx = Receiver()
    # a stream in sequence at four times the cycle: the bucket fills by 0.75 a frame
    for k in range(200):
        rx.rx(k % 16, _genuine(k), k * CYCLE / 4)
    marks = rx.watch.report()["Cmd"]["marks"]
    # frame k holds 1 + 0.75 k: over BURST_FRAMES + 1 from k = 67 on; counted, the bucket
    # starts again from empty and runs over 68 or 69 frames later (0.75 * 68 is 51 within
    # rounding); the next would be past the stream
    assert BURST_FRAMES == 50
    assert marks["too_fast"]["count"] == 2
    assert marks["too_fast"]["first_s"] == pytest.approx(67 * CYCLE / 4)
    assert marks["too_fast"]["last_s"] == pytest.approx(135.5 * CYCLE / 4, abs=CYCLE / 4)
    # each a conflict: 32 clean frames give the trust back, the next excess takes it again
    assert rx.watch.report()["Cmd"]["entries"] == 2


def test_a_late_sender_catching_up_is_not_too_fast_but_a_burst_beyond_the_tolerance_is() -> None:
    rx = Receiver()
    t = _play(rx, 100)
    # a stall of 300 cycles, then the 300 frames it owed back to back (a queued bench)
    for k in range(100, 400):
        rx.rx(k % 16, _genuine(k), t + 0.3 + (k - 100) * 1e-6)
    assert not rx.watch.seen()
    # on a steady stream, a burst of BURST_FRAMES frames at once is within the tolerance ...
    t = _play(rx, 2000, t + 0.301, k0=400)
    for k in range(2400, 2400 + BURST_FRAMES):
        rx.rx(k % 16, _genuine(k), t + (k - 2400) * 1e-6)
    assert not rx.watch.seen()
    # ... and a few more is too fast
    for k in range(2400 + BURST_FRAMES, 2405 + BURST_FRAMES):
        rx.rx(k % 16, _genuine(k), t + 1e-4)
    assert rx.watch.report()["Cmd"]["marks"]["too_fast"]["count"] == 1


def test_a_frame_on_an_own_id_distrusts_the_linked_ids_and_secoc_refusals_only_count() -> None:
    rx = Receiver(linked={"Own": ("Cmd",)})
    t = _play(rx, 10)
    rx.watch.other("Cmd", t, Mark.BAD_MAC)
    assert rx.watch.trusted("Cmd") and rx.watch.seen() and not rx.watch.untrusted_any()
    rx.watch.other("Own", t, Mark.OWN_ID)
    assert not rx.watch.trusted("Cmd") and rx.watch.untrusted_any()
    report = rx.watch.report(id_of={"Cmd": 0x100, "Own": 0x110})
    assert report["Own"]["marks"]["own_id"]["count"] == 1 and report["Own"]["id"] == "0x110"
    assert report["Cmd"]["marks"]["bad_mac"]["count"] == 1 and report["Cmd"]["entries"] == 1


def test_the_cycles_come_from_the_dbc_and_the_tick() -> None:
    codec = FrameCodec()
    watch = SenderWatch.for_codec(codec, ["Sensors", "CurrentCommand", "EcuStatus"], 0.01)
    # EcuStatus at the DBC's 100 ms; the per-tick messages at the run's 10 ms
    c = next_counter(0)
    for k in range(30):
        assert watch.frame("EcuStatus", k * 0.1, E2EStatus.OK, c, bytes([k]))
        c = next_counter(c)
    for k in range(300):
        assert watch.frame("Sensors", k * 0.01, E2EStatus.OK, k % 16, bytes([k % 256, 1]))
    assert not watch.seen()
