"""The communication channel between master and slave: delay, jitter and packet loss, seeded.

One :class:`Channel` per direction. Every 1 ms tick a side sends one packet;
it arrives ``delay + U(0, jitter)`` later (rounded to whole ticks) unless it
is lost (probability ``loss``, independent per packet). With jitter larger
than a tick, packets overtake each other: the receiver keeps only a packet
newer than the last one it used (UDP-like; the older late ones are counted
as stale) and holds the last value when nothing new arrives (zero-order hold,
the receiver's business).

Humans tolerate 300-500 ms of delay (thesis section 1.2; docs/thesis.md
section 10); the channel accepts delays up to :data:`MAX_DELAY`.
"""

import heapq
import math
from dataclasses import dataclass

import numpy as np

from tissuesim.errors import ParameterError

MAX_DELAY = 2.0
"""[s] longest one-way delay (and jitter) accepted."""


@dataclass(frozen=True)
class ChannelSpec:
    """Attributes:
    delay: constant one-way delay [s].
    jitter: extra delay of each packet, uniform in [0, jitter] [s].
    loss: probability that a packet is lost, in [0, 1).
    """

    delay: float = 0.0
    jitter: float = 0.0
    loss: float = 0.0

    def __post_init__(self) -> None:
        for name in ("delay", "jitter"):
            value = getattr(self, name)
            if not (math.isfinite(value) and 0.0 <= value <= MAX_DELAY):
                raise ParameterError(name, f"must be between 0 and {MAX_DELAY} s, got {value}")
        if not (math.isfinite(self.loss) and 0.0 <= self.loss < 1.0):
            raise ParameterError("loss", f"must be in [0, 1), got {self.loss}")


class Channel:
    """One direction of the link, on a tick grid of ``dt`` [s], random draws from ``rng``.

    Counters: ``sent``, ``lost``, ``delivered`` (used by the receiver), ``stale``
    (arrived after a newer packet).
    """

    def __init__(self, spec: ChannelSpec, dt: float, rng: np.random.Generator):
        self.spec, self.dt, self.rng = spec, dt, rng
        self._queue: list[tuple[int, int, object]] = []  # (arrival tick, send tick, packet)
        self._newest = -1
        self.sent = self.lost = self.delivered = self.stale = 0

    def send(self, k: int, packet: object) -> None:
        """Send ``packet`` at tick ``k``."""
        self.sent += 1
        s = self.spec
        if s.loss and self.rng.random() < s.loss:
            self.lost += 1
            return
        extra = self.rng.random() * s.jitter if s.jitter else 0.0
        arrival = k + int(round((s.delay + extra) / self.dt))
        heapq.heappush(self._queue, (arrival, k, packet))

    def receive(self, k: int):
        """The newest packet arrived by tick ``k`` that is newer than the last one
        returned, or None."""
        q = self._queue
        best, best_k = None, self._newest
        while q and q[0][0] <= k:
            _, sent_k, packet = heapq.heappop(q)
            if sent_k > best_k:
                if best is not None:
                    self.stale += 1  # overtaken within this tick
                best, best_k = packet, sent_k
            else:
                self.stale += 1
        if best is None:
            return None
        self._newest = best_k
        self.delivered += 1
        return best

    def in_flight(self) -> int:
        return len(self._queue)


def channel_pair(
    forward: ChannelSpec, backward: ChannelSpec, dt: float, seed: int = 0
) -> tuple[Channel, Channel]:
    """The two directions, with independent random streams from one ``seed``."""
    a, b = np.random.SeedSequence(seed).spawn(2)
    return (
        Channel(forward, dt, np.random.default_rng(a)),
        Channel(backward, dt, np.random.default_rng(b)),
    )
