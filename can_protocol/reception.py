"""What a node did with the frames it received: every refusal counted by kind, per message.

Both nodes sort each received frame in the same order of checks; the first that fails names
the kind (docs/can.md, "Receiving"):

======================  =================================================================
kind                    the frame ...
======================  =================================================================
``foreign_id``          has an ID this node does not consume (counted per ID)
``own_id``              has an ID this node sends, but was sent by someone else
``undecodable``         could not be read at all (a datagram python-can cannot unpack)
``not_secured``         SecOC on: is a classic frame, or not 20 bytes long
``bad_mac``             SecOC on: carries a MAC that does not verify
``replayed``            SecOC on: carries a freshness value not above the last accepted one
``untimely``            SecOC on: carries a freshness value too far from the receiver's clock
``wrong_length``        is not as long as its message
``wrong_crc``           fails the E2E CRC
``repeated``            repeats the last accepted counter
``wrong_sequence``      jumps the counter by more than the configured maximum
``implausible``         carries values outside the physical range of the receiver
``stale_input``         (Sensors, at the ECU) waited longer than ``ECHO_WINDOW`` ticks in the
                        socket: an answer would come too late to be used
``echo_unknown``        (a command) answers no Sensors frame the bench sent
``late_answer``         (a command) answers a Sensors frame older than the echo window
``untrusted``           passed every check, but its ID is in conflict: a second sender was
                        seen on it (:mod:`can_protocol.intrusion`), and the node acts on
                        none of its frames until it is trusted again
======================  =================================================================
"""

from __future__ import annotations

import enum
from collections import deque
from collections.abc import Callable

import can

from can_protocol.e2e import E2EStatus

__all__ = ["BEFORE_E2E", "ECHO_WINDOW", "OwnEchoes", "Reject", "Rejections", "id_key",
           "reject_of_status"]

#: Ticks an answer may lag behind the Sensors frame it answers: the bench takes no older
#: answer, and the ECU answers no Sensors frame that waited longer in its socket. Within that
#: many ticks the counters of the Sensors frames differ, so an answer's echo (counter, CRC)
#: names one frame.
ECHO_WINDOW = 8


class Reject(enum.StrEnum):
    """Why a received frame was not used (see the module's table)."""

    FOREIGN_ID = "foreign_id"
    OWN_ID = "own_id"
    UNDECODABLE = "undecodable"
    NOT_SECURED = "not_secured"
    BAD_MAC = "bad_mac"
    REPLAYED = "replayed"
    UNTIMELY = "untimely"
    WRONG_LENGTH = "wrong_length"
    WRONG_CRC = "wrong_crc"
    REPEATED = "repeated"
    WRONG_SEQUENCE = "wrong_sequence"
    IMPLAUSIBLE = "implausible"
    STALE_INPUT = "stale_input"
    ECHO_UNKNOWN = "echo_unknown"
    LATE_ANSWER = "late_answer"
    UNTRUSTED = "untrusted"


#: The kinds a node finds before its E2E check: frames it read that its E2E counters never see.
BEFORE_E2E = frozenset({Reject.FOREIGN_ID, Reject.OWN_ID, Reject.UNDECODABLE, Reject.STALE_INPUT,
                        Reject.NOT_SECURED, Reject.BAD_MAC, Reject.REPLAYED, Reject.UNTIMELY})

_OF_STATUS = {E2EStatus.WRONG_LENGTH: Reject.WRONG_LENGTH, E2EStatus.WRONG_CRC: Reject.WRONG_CRC,
              E2EStatus.REPEATED: Reject.REPEATED,
              E2EStatus.WRONG_SEQUENCE: Reject.WRONG_SEQUENCE}


def reject_of_status(status: E2EStatus) -> Reject:
    """The rejection kind of an E2E status that is not usable."""
    return _OF_STATUS[status]


def id_key(msg: can.Message) -> str:
    """``"0x555"`` (11-bit) or ``"0x1ABCDEF0x"`` (29-bit): the key of an ID in the counts."""
    return f"0x{msg.arbitration_id:X}" + ("x" if msg.is_extended_id else "")


class Rejections:
    """Counts of refused frames: ``by_message[name][kind]``, and ``foreign[id]``.

    ``on_reject(msg, message_name, kind)`` is called for every refusal except foreign IDs
    (which a flood makes countless), e.g. to log it beside a trace.
    """

    def __init__(self,
                 on_reject: Callable[[can.Message, str, str], None] | None = None) -> None:
        self.by_message: dict[str, dict[str, int]] = {}
        self.foreign: dict[str, int] = {}
        self.undecodable = 0
        self.on_reject = on_reject

    def count(self, msg: can.Message, message: str, kind: Reject) -> None:
        """One refused frame of a message of ours."""
        per = self.by_message.setdefault(message, {})
        per[kind.value] = per.get(kind.value, 0) + 1
        if self.on_reject is not None:
            self.on_reject(msg, message, kind.value)

    def count_foreign(self, msg: can.Message) -> None:
        """One frame of an ID this node does not consume."""
        key = id_key(msg)
        self.foreign[key] = self.foreign.get(key, 0) + 1

    def count_undecodable(self) -> None:
        """One datagram the bus could not unpack into a frame."""
        self.undecodable += 1

    def total(self, message: str | None = None) -> int:
        """Refused frames of one message (or of all, foreign and undecodable included)."""
        if message is not None:
            return sum(self.by_message.get(message, {}).values())
        return (sum(sum(per.values()) for per in self.by_message.values())
                + sum(self.foreign.values()) + self.undecodable)

    def as_dict(self) -> dict:
        """JSON-ready: ``{"by_message": {...}, "foreign_ids": {...}, "undecodable": n}``."""
        return {"by_message": {m: dict(sorted(k.items())) for m, k in
                               sorted(self.by_message.items())},
                "foreign_ids": dict(sorted(self.foreign.items())),
                "undecodable": self.undecodable}


class OwnEchoes:
    """The frames a node sent, to tell them from others' frames on its IDs when the bus hands
    them back (UDP multicast): the newest ``capacity`` (ID, payload) pairs, each matched once,
    in O(1). A backlog of some seconds (a flood) still finds its echoes."""

    def __init__(self, capacity: int = 8192) -> None:
        self._order: deque[tuple[int, bytes]] = deque()
        self._waiting: dict[tuple[int, bytes], int] = {}  # sent, echo not seen yet
        self._taken: dict[tuple[int, bytes], int] = {}  # echoes seen, still in the order
        self.capacity = capacity

    def sent(self, msg: can.Message) -> None:
        """Remember one frame sent."""
        key = (msg.arbitration_id, bytes(msg.data))
        self._order.append(key)
        _add(self._waiting, key, 1)
        if len(self._order) > self.capacity:
            old = self._order.popleft()
            _add(self._taken if self._taken.get(old) else self._waiting, old, -1)

    def take(self, msg: can.Message) -> bool:
        """True (and forgotten) when ``msg`` is one of ours coming back."""
        key = (msg.arbitration_id, bytes(msg.data))
        if not self._waiting.get(key):
            return False
        _add(self._waiting, key, -1)
        _add(self._taken, key, 1)
        return True


def _add(counts: dict, key: object, n: int) -> None:
    value = counts.get(key, 0) + n
    if value > 0:
        counts[key] = value
    else:
        counts.pop(key, None)
