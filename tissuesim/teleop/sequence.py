"""The sequence numbers of the bridge's commands: which one it takes, which it refuses.

Serial-number arithmetic (RFC 1982) modulo 2^32, so that the sequence may wrap: a number
is ``stale`` when it is not ahead of the last accepted one (duplicates, reordering,
replays) and a ``jump`` when it is ahead by more than :data:`SEQ_WINDOW`. So that no
single packet can lock a client out, :data:`RESYNC` packets in a row refused for their
sequence alone, each ahead of the one before by 1..:data:`SEQ_WINDOW`, restart the
sequence at the last of them. After :meth:`Sequence.restart` (a watchdog halt) and before
the first packet, any number starts anew. A wire format without sequence numbers (the
dVRK's JSON) is numbered in arrival order (:meth:`Sequence.next_arrival`), so these rules
never refuse it.
"""

SEQ_MODULUS = 2**32
"""Sequence numbers are uint32 and wrap."""

SEQ_WINDOW = 1024
"""Largest step ahead a sequence number may take [packets]: over a second of a 1 kHz stream,
more than any loss the watchdog lets pass unhalted at its default; a random 32-bit number
lands inside it once in four million."""

RESYNC = 3
"""Packets in a row refused for their sequence alone, each ahead of the one before, that
restart the sequence: a client shut out by one hostile packet is back after three of its own
(3 ms at 1 kHz, well inside the watchdog)."""


def seq_ahead(seq: int, last: int) -> int:
    """How far ``seq`` is ahead of ``last`` in serial-number arithmetic (RFC 1982) modulo
    2^32: 1 .. 2^31 - 1 ahead, 0 the same, negative behind."""
    d = (seq - last) % SEQ_MODULUS
    return d if d < SEQ_MODULUS // 2 else d - SEQ_MODULUS


class Sequence:
    """The last accepted sequence number and the run of numbers refused for their sequence
    alone (the resync rule)."""

    def __init__(self) -> None:
        self.last: int | None = None  # None: the next valid packet starts a sequence
        self._chain: tuple[int, int] | None = None  # (seq, length) refused for sequence alone

    def next_arrival(self) -> int:
        """The number of the next datagram of a format without sequence numbers."""
        return ((self.last or 0) + 1) % SEQ_MODULUS

    def judge(self, seq: int) -> str:
        """``ok``; ``resynced`` (taken: it completes :data:`RESYNC` in a row); or the
        refusal, ``stale`` or ``jump``. A number taken is recorded by :meth:`accept` only,
        once every other check has passed."""
        if self.last is None:
            return "ok"
        ahead = seq_ahead(seq, self.last)
        if 1 <= ahead <= SEQ_WINDOW:
            return "ok"
        if self._resynced(seq):
            return "resynced"
        return "stale" if ahead <= 0 else "jump"

    def accept(self, seq: int) -> None:
        self.last, self._chain = seq, None

    def restart(self) -> None:
        """Any number starts anew (the peer was silent: a restarted client may come)."""
        self.last, self._chain = None, None

    def _resynced(self, seq: int) -> bool:
        chain = self._chain
        if chain is not None and 1 <= seq_ahead(seq, chain[0]) <= SEQ_WINDOW:
            chain = (seq, chain[1] + 1)
        else:
            chain = (seq, 1)
        self._chain = chain
        return chain[1] >= RESYNC
