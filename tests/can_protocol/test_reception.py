"""Receiving: own echoes told from others' frames, refusals counted, what the kernel dropped,
the bus time of CAN FD frames."""

from __future__ import annotations

import random
import socket
import time

import can
import pytest

from can_protocol.busload import fd_frame_bits, frame_bits, loop_bus_load
from can_protocol.reception import OwnEchoes, Reject, Rejections
from can_protocol.transport import (
    IP_MULTICAST_ALL,
    hears_own_frames,
    open_bus,
    set_receive_filter,
    socket_drops,
)


def _msg(can_id: int, data: bytes) -> can.Message:
    return can.Message(arbitration_id=can_id, is_extended_id=False, data=data)


def test_own_echoes_are_matched_once_and_others_frames_are_not() -> None:
    echoes = OwnEchoes(capacity=4)
    a, b = _msg(0x110, b"\x01" * 8), _msg(0x110, b"\x02" * 8)
    echoes.sent(a)
    echoes.sent(a)  # the same frame twice (frozen sensors repeat every 16 frames)
    echoes.sent(b)
    assert echoes.take(a) and echoes.take(a)
    assert not echoes.take(a)  # a third copy is someone else's
    assert not echoes.take(_msg(0x110, b"\x03" * 8))
    for _ in range(4):  # b leaves the window unanswered: forgotten, so a late copy is foreign
        echoes.sent(_msg(0x310, b"\x09" * 8))
    assert not echoes.take(b)
    echoes.sent(a)  # what was taken earlier does not eat a new copy when it leaves the window
    for _ in range(3):
        echoes.sent(_msg(0x310, b"\x08" * 8))
    assert echoes.take(a)


def test_rejections_by_message_and_kind_with_a_log_hook() -> None:
    logged = []
    rej = Rejections(lambda msg, name, kind: logged.append((msg.arbitration_id, name, kind)))
    rej.count(_msg(0x100, bytes(8)), "CurrentCommand", Reject.WRONG_CRC)
    rej.count(_msg(0x100, bytes(8)), "CurrentCommand", Reject.WRONG_CRC)
    rej.count(_msg(0x100, bytes(8)), "CurrentCommand", Reject.IMPLAUSIBLE)
    for _ in range(5):
        rej.count_foreign(_msg(0x555, bytes(8)))
    rej.count_foreign(can.Message(arbitration_id=0x1ABCDEF, is_extended_id=True, data=b""))
    rej.count_undecodable()
    assert rej.total("CurrentCommand") == 3 and rej.total() == 10
    assert rej.as_dict() == {"by_message": {"CurrentCommand": {"implausible": 1, "wrong_crc": 2}},
                             "foreign_ids": {"0x1ABCDEFx": 1, "0x555": 5}, "undecodable": 1}
    assert logged == [(0x100, "CurrentCommand", "wrong_crc")] * 2 + [
        (0x100, "CurrentCommand", "implausible")]  # foreign frames are not logged one by one


def test_the_kernel_drops_of_a_full_udp_socket_are_read_back() -> None:
    group = f"239.74.{random.randint(1, 254)}.{random.randint(1, 254)}"
    listener = open_bus(interface="udp_multicast", channel=group)
    sender = open_bus(interface="udp_multicast", channel=group)
    try:
        assert not hears_own_frames(listener)  # the kernel drops its own frames
        assert not set_receive_filter(listener, [0x100])  # no kernel filter on UDP
        with udp_socket_of(listener) as sock:
            sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
        before = socket_drops(listener)
        for i in range(300):
            sender.send(_msg(0x555, i.to_bytes(8, "little")))
        time.sleep(0.1)
        read = 0
        while listener.recv(0.0) is not None:
            read += 1
        dropped = socket_drops(listener) - before
        assert dropped > 0
        # everything the listener got was read or dropped
        assert read + dropped == 300
    finally:
        listener.shutdown()
        sender.shutdown()


def test_on_loopback_a_bus_gets_no_frame_of_its_own_but_every_other_one() -> None:
    """Two buses kept on loopback and a plain python-can one on the same group, each sending
    on the same ID: a kept bus reads back none of its own frames (its own source is blocked
    in the kernel) and all of the others', so a frame someone else sends on its ID still
    comes; the plain bus reads its own back, and says so."""
    group = f"239.74.{random.randint(1, 254)}.{random.randint(1, 254)}"
    a = open_bus(interface="udp_multicast", channel=group)
    b = open_bus(interface="udp_multicast", channel=group)
    plain = can.Bus(interface="udp_multicast", channel=group)
    keep_on_loopback_only_membership(plain, group)
    try:
        assert not hears_own_frames(a) and not hears_own_frames(b) and hears_own_frames(plain)
        for bus, marker in ((a, 1), (b, 2), (plain, 3)):
            for i in range(5):
                bus.send(_msg(0x100, bytes([marker, i])))
        time.sleep(0.1)

        def markers(bus: can.BusABC) -> list[int]:
            out = []
            while (m := bus.recv(0.05)) is not None:
                out.append(m.data[0])
            return sorted(out)

        assert markers(a) == [2] * 5 + [3] * 5
        assert markers(b) == [1] * 5 + [3] * 5
        assert markers(plain) == [1] * 5 + [2] * 5 + [3] * 5
    finally:
        for bus in (a, b, plain):
            bus.shutdown()


def keep_on_loopback_only_membership(bus: can.BusABC, group: str) -> None:
    """What :func:`keep_on_loopback` does without the own-frame block: send and join on lo,
    and hear only this group (not the frames of a bench on another group of this machine)."""
    lo, g = socket.inet_aton("127.0.0.1"), socket.inet_aton(group)
    with udp_socket_of(bus) as sock:
        sock.setsockopt(socket.IPPROTO_IP, IP_MULTICAST_ALL, 0)
        sock.setsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_IF, lo)
        try:
            sock.setsockopt(socket.IPPROTO_IP, socket.IP_DROP_MEMBERSHIP, g + bytes(4))
        except OSError:
            pass
        sock.setsockopt(socket.IPPROTO_IP, socket.IP_ADD_MEMBERSHIP, g + lo)


def udp_socket_of(bus: can.BusABC) -> socket.socket:
    """The socket of a ``udp_multicast`` bus through python-can's public ``fileno()``: a
    duplicate descriptor of the same socket (options set on it are the bus's; closing it
    leaves the bus open)."""
    return socket.fromfd(bus.fileno(), socket.AF_INET, socket.SOCK_DGRAM)


def test_no_drop_count_for_a_bus_without_a_socket() -> None:
    bus = can.Bus(interface="virtual", channel=f"drops-{time.monotonic_ns()}")
    try:
        assert socket_drops(bus) is None and not hears_own_frames(bus)
    finally:
        bus.shutdown()


def _fd_bits_by_field(n: int) -> tuple[int, int]:
    """CAN FD base frame, field by field (ISO 11898-1:2015), worst-case stuffing."""
    arbitration = [1, 11, 1, 1, 1, 1, 1]  # SOF, ID, RRS, IDE, FDF, res, BRS
    tail = [1, 1, 1, 7, 3]  # CRC delimiter, ACK slot, ACK delimiter, EOF, intermission
    nominal = sum(arbitration) + (sum(arbitration) - 1) // 4 + sum(tail)
    dynamic = 1 + 4 + 8 * n  # ESI, DLC, data
    crc = 17 if n <= 16 else 21
    fixed = 1 + (4 + crc - 1) // 4  # before the stuff count, then after every 4th bit
    return nominal, dynamic + dynamic // 4 + 4 + crc + fixed


@pytest.mark.parametrize("n", [0, 8, 12, 16, 20, 64])
def test_fd_frame_bits_by_field(n: int) -> None:
    assert fd_frame_bits(n) == _fd_bits_by_field(n)


def test_secured_traffic_costs_less_bus_time_with_a_fast_data_phase() -> None:
    assert fd_frame_bits(20) == (34, 238)
    with pytest.raises(ValueError):
        fd_frame_bits(9)
    classic = loop_bus_load(1000)
    fd = loop_bus_load(1000, secured=True, data_bitrate=2_000_000)
    slow = loop_bus_load(1000, secured=True, data_bitrate=500_000)
    # per tick: 2 frames of 135 bits (classic) against 34 + 238/4 bit times (FD, 2 Mbit/s)
    per_tick_classic = 2 * frame_bits(8)
    assert classic.bits_per_second == pytest.approx(per_tick_classic * 1000 + 2 * 135 * 10)
    assert fd.bits_per_second == pytest.approx(2 * (34 + 238 / 4) * 1000 + 2 * (34 + 59.5) * 10)
    assert fd.load < classic.load < slow.load
    assert "CAN FD data phase 2 Mbit/s" in fd.summary()
