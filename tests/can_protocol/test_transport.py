"""python-can's UDP multicast bus kept on loopback: the group is the bus, nothing leaks."""

import ipaddress
import random
import socket

import can

from can_protocol.transport import keep_on_loopback


def _group():
    return f"239.74.{random.randint(1, 254)}.{random.randint(1, 254)}"


def _bus(group):
    bus = can.Bus(interface="udp_multicast", channel=group)
    assert keep_on_loopback(bus)
    return bus


def _drain(bus, timeout=0.2):
    out = []
    while (msg := bus.recv(timeout)) is not None:
        out.append(msg)
    return out


def test_buses_on_different_groups_do_not_hear_each_other():
    g1 = _group()
    g2 = g1.rsplit(".", 1)[0] + "." + str((int(g1.rsplit(".", 1)[1]) % 254) + 1)
    a, a2, b = _bus(g1), _bus(g1), _bus(g2)
    try:
        for i in range(20):
            a.send(can.Message(arbitration_id=0x110, data=bytes([i] * 8), is_extended_id=False))
        got_same = _drain(a2)
        got_other = _drain(b)
        assert [m.data[0] for m in got_same] == list(range(20))  # once each, in order
        assert got_other == []
    finally:
        for bus in (a, a2, b):
            bus.shutdown()


def test_traffic_stays_on_loopback():
    bus = _bus(_group())
    try:
        # python-can's public fileno(): a duplicate descriptor of the bus's own socket
        with socket.fromfd(bus.fileno(), socket.AF_INET, socket.SOCK_DGRAM) as sock:
            out_if = sock.getsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_IF, 4)
        # a loopback address of the bus's own (127/8), the source its own frames are told by
        assert ipaddress.ip_address(socket.inet_ntoa(out_if)).is_loopback
    finally:
        bus.shutdown()


def test_other_buses_are_left_alone():
    bus = can.Bus(interface="virtual", channel="t")
    try:
        assert keep_on_loopback(bus) is False
    finally:
        bus.shutdown()
