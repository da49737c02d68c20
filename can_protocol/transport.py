"""Transport details both sides share: keeping python-can's UDP multicast on this machine.

python-can's ``udp_multicast`` bus joins its group on the interface of the default route and
sends there too, so the traffic of a bench on one machine would go out on the network. On
this machine's loopback instead it stays local (and a send costs about half). Call
:func:`keep_on_loopback` right after opening such a bus; other buses are left alone.
"""

from __future__ import annotations

import socket
import struct

import can

LOOPBACK = "127.0.0.1"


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
    return True
