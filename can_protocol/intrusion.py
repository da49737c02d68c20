"""A second sender on an ID: seen from the stream's shape, and the trust a node keeps in it.

E2E cannot tell a genuine frame from a forged one, but a second sender on an ID leaves marks
in the stream (docs/can.md, "A second sender"). Each node keeps one :class:`SenderWatch`
over the messages it receives and counts, per message and kind, with the first and last
receive time:

=====================  ==================================================================
kind                   seen when
=====================  ==================================================================
``interleaved``        frames out of sequence (a counter jump ahead, beyond the maximum step)
                       came, and then the accepted sequence went on: two sequences on one
                       ID (the count is the out-of-sequence frames). A frame *behind* the
                       accepted counter is a late one of the same sender (delayed, reordered:
                       E2E refuses it), no mark
``duplicate_counter``  a frame repeats the counter of a usable frame of the same ID, with
                       other data (a genuine repeat carries the same bytes)
``too_fast``           the ID carries more frames than its cycle allows: a leaky bucket
                       that fills by one per frame and drains by one per cycle holds more
                       than ``burst`` frames (a silence banks the frames it owes, up to
                       ``CREDIT_CYCLES``: a late sender catching up is no second sender);
                       then the bucket starts again from empty (a genuine stream keeps
                       its level: it would stay over for ever)
``own_id``             a frame on an ID this node sends that it did not send
``bad_mac`` ...        SecOC refused it (``bad_mac``, ``not_secured``, ``replayed``,
                       ``untimely``): a sender without the key
=====================  ==================================================================

The first three, on a received ID, are a *conflict*: the ID is untrusted at once, the node
acts on none of its frames (the bench applies its failsafe command, the ECU its failsafe
output) and trusts it again only after ``trust_after`` usable frames in a row with no mark
between them (``TRUST_AFTER``). An own ID in conflict distrusts the received IDs it is
``linked`` to (the bench: a forged Sensors frame makes the ECU's answers suspect). SecOC
refusals are counted and named but leave the ID trusted: the MAC tells the genuine frames
apart, and a forger without the key cannot stop the genuine sender that way.

Interleaving and duplicates count only while the accepted sequence is alive (its last
usable frame no older than ``alive_s``): a sender that restarted after a silence starts a
new sequence, which E2E follows (resync), and is no second sender.
"""

from __future__ import annotations

import enum
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field

from can_protocol.codec import FrameCodec
from can_protocol.e2e import COUNTER_MODULO, E2EStatus, next_counter

__all__ = ["ALIVE_CYCLES", "BURST_FRAMES", "CONFLICTS", "CREDIT_CYCLES", "TRUST_AFTER", "Mark",
           "SenderWatch"]

#: Usable frames in a row, no mark between them, that give an ID in conflict its trust back:
#: two turns of the 4-bit counter, so that a second sender that shows itself less often than
#: every 32 cycles is still seen before the ID is trusted again.
TRUST_AFTER = 32
#: Frames beyond the cycle's count that the leaky bucket of ``too_fast`` tolerates. Measured
#: on clean runs (docs/can.md, "A second sender"): a late tick's catch-up sends the Sensors
#: frames it owes back to back, and the ECU answers each, so a stall of the bench shows as a
#: burst of its length in cycles; 50 covers the stalls of tens of ms of a loaded host.
BURST_FRAMES = 50
#: Cycles of silence whose frames a sender may send late, back to back, without being too
#: fast: the bench's ``queue`` strategy runs a stall's ticks back to back, and the ECU
#: answers each (a stall of 0.3 s is 300 frames at once at 1 kHz).
CREDIT_CYCLES = 1000
#: Cycles the accepted sequence stays alive after its last usable frame (at least 20 ms).
ALIVE_CYCLES = 20
_ALIVE_MIN_S = 0.020
#: Counter steps ahead of the accepted one that a frame out of sequence may be (half the
#: range); further is behind: a late frame of the same sender.
_AHEAD = COUNTER_MODULO // 2


class Mark(enum.StrEnum):
    """A mark of a second sender (see the module's table)."""

    INTERLEAVED = "interleaved"
    DUPLICATE_COUNTER = "duplicate_counter"
    TOO_FAST = "too_fast"
    OWN_ID = "own_id"
    NOT_SECURED = "not_secured"
    BAD_MAC = "bad_mac"
    REPLAYED = "replayed"
    UNTIMELY = "untimely"


#: The marks that put an ID in conflict (the others are named, the ID stays trusted).
CONFLICTS = frozenset({Mark.INTERLEAVED, Mark.DUPLICATE_COUNTER, Mark.TOO_FAST})


@dataclass
class _Seen:
    count: int = 0
    first: float = 0.0
    last: float = 0.0


@dataclass
class _IdState:
    """What one node knows of one message's stream."""

    cycle_s: float
    alive_s: float
    data_of: dict[int, bytes] = field(default_factory=dict)  # counter -> its usable frame
    last_usable: float | None = None  # when the sequence's newest frame came
    last_counter: int = 0  # the counter of the sequence's newest frame
    pending: tuple[int, bytes, float] | None = None  # the last usable frame, not yet taken
    out_of_sequence: int = 0  # frames beyond the maximum step since the last usable one
    candidate: int = -1  # the counter of the last of them
    level: float = 0.0  # the leaky bucket [frames]
    level_t: float | None = None
    level_max: float = 0.0
    clean: int = 0  # usable frames in a row since the last conflict
    since: float | None = None  # untrusted since (None: trusted)
    entries: int = 0
    untrusted_s: float = 0.0
    refused: int = 0  # frames not used because the ID was untrusted
    marks: dict[str, _Seen] = field(default_factory=dict)


class SenderWatch:
    """One node's watch over the messages it receives and sends.

    Args:
        cycles: each watched message's cycle [s] (received and own ones).
        linked: own message -> the received messages a conflict on it distrusts.
        trust_after: usable frames in a row that end a conflict.
        burst: frames beyond the cycle's count the rate check tolerates.
    """

    def __init__(self, cycles: Mapping[str, float], linked: Mapping[str, tuple[str, ...]] = (),
                 trust_after: int = TRUST_AFTER, burst: float = BURST_FRAMES) -> None:
        self._ids = {name: _IdState(c, max(_ALIVE_MIN_S, ALIVE_CYCLES * c))
                     for name, c in cycles.items()}
        self._linked = dict(linked)
        self.trust_after = int(trust_after)
        self.burst = float(burst)

    @classmethod
    def for_codec(cls, codec: FrameCodec, names: Iterable[str], tick_s: float,
                  linked: Mapping[str, tuple[str, ...]] = ()) -> SenderWatch:
        """A watch over ``names`` with their cycles from the DBC: a message of the DBC's
        shortest cycle is sent every tick, so its cycle is the run's ``tick_s`` [s]; the
        others (the 10 Hz status frames) keep the DBC's."""
        cycles = {n: codec.layout(n).cycle_time for n in names}
        shortest = min((c for c in cycles.values() if c), default=tick_s)
        watch = cls({n: tick_s if not c or c <= shortest else c for n, c in cycles.items()},
                    linked)
        codec.on_accept(lambda dec: watch.accepted(dec.name, dec.counter))
        return watch

    # -- what a node tells the watch -----------------------------------------------------
    def frame(self, name: str, t: float, status: E2EStatus, counter: int,
              data: bytes) -> bool:
        """One frame of a received message that reached E2E at receive time ``t`` [s], its
        E2E ``status`` (judged, not yet accepted), ``counter`` and authentic ``data``: True
        when the node may act on it (the ID is trusted)."""
        st = self._ids[name]
        conflict = self._rate(name, st, t)
        alive = st.last_usable is not None and t - st.last_usable <= st.alive_s
        # a frame that continues the frames out of sequence is their sender's, whose counter
        # comes round to the old sequence's (one sender after a loss): no second sequence
        new_run = st.out_of_sequence > 0 and counter == next_counter(st.candidate)
        if status is E2EStatus.REPEATED:
            if new_run:
                st.candidate = counter
            elif alive and st.data_of.get(counter, data) != data:
                conflict |= self._mark(name, Mark.DUPLICATE_COUNTER, t)
        elif status is E2EStatus.WRONG_SEQUENCE:
            ahead = (counter - st.last_counter) % COUNTER_MODULO <= _AHEAD
            if ahead or new_run:  # a late frame, behind the accepted one, is no sequence
                st.out_of_sequence += 1
                st.candidate = counter
        elif status.usable:
            if new_run:  # the run goes on, whether or not the node takes this frame
                st.candidate = counter
            elif status is not E2EStatus.RESYNC and st.out_of_sequence and alive:
                conflict |= self._mark(name, Mark.INTERLEAVED, t, st.out_of_sequence)
                st.out_of_sequence = 0
            st.pending = (counter, data, t)
        if conflict:
            self._distrust(st, t)
        elif status.usable and st.since is not None:
            st.clean += 1
            if st.clean >= self.trust_after:
                st.untrusted_s += t - st.since
                st.since = None
        if st.since is not None:
            st.refused += 1
            return False
        return True

    def accepted(self, name: str, counter: int) -> None:
        """The node moved the sequence of ``name`` on with its last usable frame (of
        ``counter``): that frame is the sequence's newest, what repeats and continuations
        are judged against. A usable frame the node refused (an implausible value) is not:
        E2E keeps its sequence where it was, and so does the watch."""
        st = self._ids.get(name)
        if st is None or st.pending is None or st.pending[0] != counter:
            return
        counter, data, t = st.pending
        st.pending = None
        st.out_of_sequence = 0
        st.data_of[counter] = data
        st.last_usable = t
        st.last_counter = counter

    def other(self, name: str, t: float, mark: Mark) -> None:
        """A frame of ``name`` that someone else sent: on an own ID (``OWN_ID``) or refused
        by SecOC, at ``t`` [s]."""
        self._mark(name, mark, t)
        if mark is Mark.OWN_ID:  # an own ID hears no frames of ours: the linked ones pay
            for linked in self._linked.get(name, ()):
                self._distrust(self._ids[linked], t)

    # -- what the node asks --------------------------------------------------------------
    def trusted(self, name: str) -> bool:
        """False while ``name`` is in conflict."""
        return self._ids[name].since is None

    def untrusted_any(self) -> bool:
        """True while any watched message is in conflict (the status frame's flag)."""
        return any(st.since is not None for st in self._ids.values())

    def seen(self) -> bool:
        """True when any mark of a second sender was counted."""
        return any(st.marks for st in self._ids.values())

    def report(self, now: float | None = None, id_of: Mapping[str, int] | None = None,
               shift_s: float = 0.0) -> dict:
        """JSON-ready, per message with marks or a conflict: ``id``, ``marks`` (kind ->
        count, ``first_s``, ``last_s``: the receive times plus ``shift_s`` [s], e.g. to the
        epoch), the conflicts (``entries``, ``untrusted_ms`` up to ``now``, ``refused``
        frames) and the most the rate check's bucket held."""
        out = {}
        for name, st in self._ids.items():
            if not st.marks and not st.entries:
                continue
            open_s = (now - st.since) if now is not None and st.since is not None else 0.0
            entry = {"marks": {k: {"count": s.count, "first_s": round(s.first + shift_s, 6),
                                   "last_s": round(s.last + shift_s, 6)}
                               for k, s in sorted(st.marks.items())},
                     "entries": st.entries, "refused": st.refused,
                     "untrusted_ms": round(1e3 * (st.untrusted_s + open_s), 3),
                     "untrusted_now": st.since is not None,
                     "burst_max": round(st.level_max, 2)}
            if id_of is not None and name in id_of:
                entry["id"] = f"0x{id_of[name]:X}"
            out[name] = entry
        return out

    def burst_max(self) -> dict[str, float]:
        """The most each message's rate bucket held [frames] (for measuring ``burst``)."""
        return {name: round(st.level_max, 2) for name, st in self._ids.items()}

    # -- inside ----------------------------------------------------------------------------
    def _rate(self, name: str, st: _IdState, t: float) -> bool:
        if st.level_t is not None:
            st.level = max(-CREDIT_CYCLES, st.level - max(0.0, t - st.level_t) / st.cycle_s)
        st.level += 1.0
        st.level_t = t
        st.level_max = max(st.level_max, st.level)
        if st.level <= self.burst + 1.0:
            return False
        st.level = 0.0  # the frames ahead of the cycle are counted: a new budget from here
        return self._mark(name, Mark.TOO_FAST, t)

    def _mark(self, name: str, mark: Mark, t: float, n: int = 1) -> bool:
        """Count ``n`` frames of ``mark`` on ``name`` at ``t``; True (a conflict, for
        the callers that test for one)."""
        seen = self._ids[name].marks.setdefault(mark.value, _Seen(first=t))
        seen.count += n
        seen.last = t
        return True

    def _distrust(self, st: _IdState, t: float) -> None:
        st.clean = 0
        if st.since is None:
            st.since = t
            st.entries += 1
