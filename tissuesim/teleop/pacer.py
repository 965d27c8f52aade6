"""Holding a loop to the wall clock: one tick per ``dt``, and a schedule that slips rather
than catching up (the bridge's services, :mod:`tissuesim.teleop.psm_service` and
:mod:`tissuesim.teleop.udp_master`, are paced by it)."""

import time

SLIP = 0.01
"""[s] a loop this far behind its schedule slips: the schedule restarts from now (a burst of
ticks to catch up would send the client a burst of old states)."""


class Pacer:
    """Holds a loop to one tick per ``dt`` [s] of wall clock (sleeps; never busy-waits).

    A loop more than ``slip`` [s] behind (a busy machine) does not run ticks back to back
    to catch up: its schedule restarts from now, the time lost counted in ``slipped`` [s]
    and ``slips``; the simulation then runs behind the wall clock by that much."""

    def __init__(self, dt: float, enabled: bool = True, slip: float = SLIP):
        self.dt, self.enabled, self.slip = dt, enabled, slip
        self._t0: float | None = None
        self.late = 0  # ticks that started after their deadline
        self.slips = 0
        self.slipped = 0.0

    def start_of(self, k: int) -> float | None:
        """The scheduled wall-clock start [s, perf_counter] of tick ``k`` (None before the
        schedule starts, at the end of tick 1)."""
        return None if self._t0 is None else self._t0 + (k - 1) * self.dt

    def wait(self, k: int) -> None:
        if not self.enabled:
            return
        now = time.perf_counter()
        if self._t0 is None:
            self._t0 = now - k * self.dt
        delay = self._t0 + k * self.dt - now
        if delay > 0:
            time.sleep(delay)
            return
        self.late += 1
        if -delay > self.slip:
            self._t0 = now - k * self.dt
            self.slips += 1
            self.slipped += -delay
