"""Transport details both sides share: keeping python-can's UDP multicast on this machine,
receive filters, and what the kernel dropped.

python-can's ``udp_multicast`` bus joins its group on the interface of the default route and
sends there too, so the traffic of a bench on one machine would go out on the network. On
this machine's loopback instead it stays local (and a send costs about half). On Linux a
socket bound to python-can's port also receives every other group that any socket on the
machine joined (``IP_MULTICAST_ALL``), so two benches on different groups would hear each
other; this turns that off, so that the group is the bus. Call
:func:`keep_on_loopback` right after opening such a bus; other buses are left alone. It also
enlarges the socket's receive buffer, so that a reader that stalls for a while (a loaded
machine) loses no frames, and drops what arrived from other groups before it was done.

Own frames: on loopback every socket joined to the group gets every datagram, the sender's own
included, so each node would read back what it sent (and pay for it). :func:`keep_on_loopback`
therefore gives each bus a loopback source address of its own (127.a.b.c, the whole /8 is
local) and blocks that source on the bus's membership (``IP_BLOCK_SOURCE``): the kernel drops
the bus's own frames, as SocketCAN does, while frames anyone else sends, on any ID, still
come. Where the kernel refuses, the bus keeps 127.0.0.1 and hears its own frames
(:func:`hears_own_frames`).

Receive filters: on SocketCAN :func:`open_bus` with ``receive_ids`` sets python-can's
``can_filters``, which the kernel applies, so a flood of other IDs never reaches the process.
Other buses deliver every frame and the receiver filters in its own receive path
(python-can's software filter would make ``recv(0)`` return nothing after one foreign frame).
"""

from __future__ import annotations

import os
import socket
import struct
import weakref
from collections.abc import Iterable
from typing import Any

import can

from can_protocol.errors import BusUnavailableError

LOOPBACK = "127.0.0.1"
IP_MULTICAST_ALL = getattr(socket, "IP_MULTICAST_ALL", 49)  # Linux, <linux/in.h>
RECEIVE_BUFFER = 8 * 1024 * 1024  # bytes: about 10,000 frames, some seconds of a stalled reader
SO_MEMINFO = getattr(socket, "SO_MEMINFO", 55)  # Linux, <asm-generic/socket.h>
SK_MEMINFO_DROPS = 8  # index in the u32 array SO_MEMINFO returns (<linux/sock_diag.h>)
IP_BLOCK_SOURCE = getattr(socket, "IP_BLOCK_SOURCE", 38)  # Linux, <linux/in.h>
#: The sockets whose own frames the kernel drops (see the module's docstring).
_OWN_SOURCE_BLOCKED: weakref.WeakSet[socket.socket] = weakref.WeakSet()


def keep_on_loopback(bus: can.BusABC) -> bool:
    """Move an IPv4 ``udp_multicast`` bus's sending and group membership to loopback.

    Returns True when the bus was moved, False for any other bus (nothing done).
    """
    multicast = getattr(bus, "_multicast", None)
    sock = getattr(multicast, "_socket", None)
    group = getattr(multicast, "group", None)
    if sock is None or group is None or ":" in str(group):
        return False
    lo = socket.inet_aton(LOOPBACK)
    g = socket.inet_aton(group)
    sock.setsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_IF, lo)
    try:
        sock.setsockopt(socket.IPPROTO_IP, socket.IP_DROP_MEMBERSHIP,
                        g + struct.pack("@I", socket.INADDR_ANY))
    except OSError:
        pass  # not joined on the default interface (no default route): nothing to drop
    sock.setsockopt(socket.IPPROTO_IP, socket.IP_ADD_MEMBERSHIP, g + lo)
    try:  # Linux delivers every group joined by any socket on the port unless told not to
        sock.setsockopt(socket.IPPROTO_IP, IP_MULTICAST_ALL, 0)
    except OSError:
        pass
    _block_own_frames(sock, g, lo)
    _enlarge_receive_buffer(sock)
    _discard_queued(sock)
    return True


def _block_own_frames(sock: socket.socket, group: bytes, lo: bytes) -> bool:
    """Send from a loopback address of this socket's own and block it as a source of
    ``group`` (joined on ``lo``); True when the kernel took both, else the socket is left
    sending from 127.0.0.1 (its own frames come back)."""
    a, b, c = os.urandom(3)
    own = socket.inet_aton(f"127.{1 + a % 254}.{b}.{1 + c % 254}")  # never 127.0.0.1
    try:
        sock.setsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_IF, own)
        sock.setsockopt(socket.IPPROTO_IP, IP_BLOCK_SOURCE, group + lo + own)
    except OSError:
        sock.setsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_IF, lo)
        return False
    _OWN_SOURCE_BLOCKED.add(sock)
    return True


def _discard_queued(sock: socket.socket) -> int:
    """Drop the datagrams that reached the socket before the options above took effect (other
    groups on the same port: another run's frames); how many there were."""
    timeout = sock.gettimeout()
    sock.setblocking(False)
    n = 0
    try:
        while True:
            sock.recv(65536)
            n += 1
    except OSError:  # BlockingIOError: nothing left
        pass
    finally:
        sock.settimeout(timeout)
    return n


def _enlarge_receive_buffer(sock: socket.socket) -> None:
    """A UDP socket drops datagrams when its reader stalls and the buffer is full; a CAN
    controller would not. Ask for a large buffer (beyond rmem_max only when root)."""
    force = getattr(socket, "SO_RCVBUFFORCE", None)
    try:
        if force is not None:
            sock.setsockopt(socket.SOL_SOCKET, force, RECEIVE_BUFFER)
            return
    except OSError:
        pass
    try:
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, RECEIVE_BUFFER)
    except OSError:
        pass


def enlarge_receive_buffer(bus: can.BusABC) -> bool:
    """Give the bus's socket the large receive buffer (done already for UDP multicast and for
    a filtered SocketCAN bus), for a reader that reads in bursts; False when the bus has no
    socket."""
    sock = _socket_of(bus)
    if sock is not None:
        _enlarge_receive_buffer(sock)
    return sock is not None


def _socket_of(bus: can.BusABC) -> socket.socket | None:
    sock = getattr(bus, "socket", None)  # SocketCAN
    if sock is None:
        sock = getattr(getattr(bus, "_multicast", None), "_socket", None)  # UDP multicast
    return sock if isinstance(sock, socket.socket) else None


def is_socketcan(bus: can.BusABC) -> bool:
    """True for python-can's SocketCAN bus (kernel filters, no own frames looped back)."""
    return type(bus).__module__.startswith("can.interfaces.socketcan")


def hears_own_frames(bus: can.BusABC) -> bool:
    """True when the bus hands a process the frames it sent itself (UDP multicast, unless
    :func:`keep_on_loopback` had the kernel drop them)."""
    sock = getattr(getattr(bus, "_multicast", None), "_socket", None)
    return sock is not None and sock not in _OWN_SOURCE_BLOCKED


def set_receive_filter(bus: can.BusABC, receive_ids: Iterable[int]) -> bool:
    """Let the kernel pass only ``receive_ids`` (11-bit) to this bus; True when it does
    (SocketCAN), False for any other bus (nothing set: the receiver filters)."""
    if not is_socketcan(bus):
        return False
    bus.set_filters([{"can_id": i, "can_mask": 0x7FF, "extended": False}
                     for i in sorted(set(receive_ids))])
    sock = _socket_of(bus)
    if sock is not None:  # the kernel's default holds some 250 frames: a stall of a second
        _enlarge_receive_buffer(sock)
    return True


def socket_drops(bus: can.BusABC) -> int | None:
    """Frames the kernel dropped because this bus's socket buffer was full (Linux
    ``SO_MEMINFO``), None where it cannot say."""
    sock = _socket_of(bus)
    if sock is None:
        return None
    try:
        raw = sock.getsockopt(socket.SOL_SOCKET, SO_MEMINFO, 4 * (SK_MEMINFO_DROPS + 1))
    except OSError:
        return None
    if len(raw) < 4 * (SK_MEMINFO_DROPS + 1):
        return None
    return struct.unpack_from("@I", raw, 4 * SK_MEMINFO_DROPS)[0]


def open_bus(receive_ids: Iterable[int] | None = None, **kwargs: Any) -> can.BusABC:
    """``can.Bus(**kwargs)``, kept on loopback when it is UDP multicast, with the kernel
    filter of :func:`set_receive_filter` when ``receive_ids`` is given; python-can's assorted
    errors for a bus that will not open become one :class:`BusUnavailableError` line."""
    where = " ".join(str(kwargs[k]) for k in ("interface", "channel") if kwargs.get(k))
    try:
        bus = can.Bus(**kwargs)
    except Exception as exc:  # python-can raises assorted errors for a bad configuration
        first = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise BusUnavailableError(f"cannot open the CAN bus {where or '(python-can config)'}: "
                                  f"{first}") from exc
    keep_on_loopback(bus)
    if receive_ids is not None:
        set_receive_filter(bus, receive_ids)
    return bus
