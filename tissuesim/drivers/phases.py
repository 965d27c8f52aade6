"""The phases of a scan, recorded as the ``scan_phase`` column (one list for every scan)."""

from enum import IntEnum


class ScanPhase(IntEnum):
    """What a scan is doing at a step: a raster's press cycle (travel, press, hold,
    retract, done) and a sliding scan's legs (slide along a row, shift to the next, the
    force ramps in and out)."""

    TRAVEL = 0
    PRESS = 1
    HOLD = 2
    RETRACT = 3
    DONE = 4
    SLIDE = 5
    SHIFT = 6
    FORCE_RAMP = 7

    @classmethod
    def legend(cls, last: "ScanPhase | None" = None) -> str:
        """``"0 travel, 1 press, ..."`` up to ``last`` (the column's description)."""
        phases = [p for p in cls if last is None or p <= last]
        return ", ".join(f"{p.value} {p.name.lower().replace('_', ' ')}" for p in phases)
