"""A job's indentation protocol as the user gives it (SI), checked but not yet sampled,
and the sample budget of one run.

The protocol is sampled once, at the session's physics step, by the job that runs it
(:meth:`Protocol.history`); the command line only turns its options into one.
"""

import math
from dataclasses import dataclass

from tissuesim import protocols
from tissuesim.curves import read_curve
from tissuesim.errors import ProtocolError, ValidityError

KINDS = ("step", "ramp", "ramp-hold", "cycle", "file")

MAX_SAMPLES = 2_000_000
"""Largest recorded history [samples] (33 min at 1 ms; a 3-column CSV of about 150 MB)."""


@dataclass(frozen=True)
class Protocol:
    """A protocol as the options give it, SI, checked but not yet sampled.

    Attributes:
        kind: step, ramp, ramp-hold, cycle or file.
        depth: [m]; rate: [m/s]; hold: [s]; cycles: count (None where not used).
        file: history file (file protocol).
    """

    kind: str
    depth: float | None = None
    rate: float | None = None
    hold: float | None = None
    cycles: int | None = None
    file: str | None = None

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ProtocolError(f"unknown protocol {self.kind!r} (known: {', '.join(KINDS)})")
        if self.kind == "file":
            if not self.file:
                raise ProtocolError("a file protocol needs its file")
            return
        if not (self.depth is not None and math.isfinite(self.depth) and self.depth > 0):
            raise ProtocolError(f"the protocol's depth must be > 0 [m], got {self.depth}")
        if self.kind != "step" and not (
            self.rate is not None and math.isfinite(self.rate) and self.rate > 0
        ):
            raise ProtocolError(f"a {self.kind} protocol needs a rate > 0 [m/s], got {self.rate}")
        if self.kind == "step" and not (self.hold is not None and self.hold > 0):
            raise ProtocolError(f"a step protocol needs a hold > 0 [s], got {self.hold}")
        if self.hold is not None and not (math.isfinite(self.hold) and self.hold >= 0):
            raise ProtocolError(f"the protocol's hold must be >= 0 [s], got {self.hold}")
        if self.kind == "cycle" and not (self.cycles is not None and self.cycles >= 1):
            raise ProtocolError(f"a cycle protocol needs cycles >= 1, got {self.cycles}")

    @property
    def duration(self) -> float:
        """[s], known before sampling (a file: 0 until it is read)."""
        if self.kind == "file":
            return 0.0
        ramp = self.depth / self.rate if self.rate else 0.0  # a step has no ramp
        hold = self.hold or 0.0
        return self.cycles * (2 * ramp + hold) + hold if self.kind == "cycle" else ramp + hold

    @property
    def corners(self) -> int:
        """Corner points of the depth path, a bound on its samples whatever the period."""
        return 4 * (self.cycles or 0) + 4

    def history(self, dt: float | None = None) -> protocols.History:
        """The protocol sampled every ``dt`` [s] (a file keeps its own samples)."""
        if self.kind == "file":
            return read_history(self.file)
        if self.kind == "step":
            return protocols.ideal_step(self.depth, self.hold, dt)
        if self.kind == "cycle":
            return protocols.cycles(self.depth, self.rate, self.cycles, dt, self.hold)
        return protocols.ramp_hold(self.depth, self.rate, self.hold or 0.0, dt)


def read_history(path: str) -> protocols.History:
    """The depth history of a file in either format :func:`tissuesim.curves.read_curve` reads
    (an SI CSV or a testing-machine export, its force column ignored), times from its
    first sample [s], depths [m]."""
    curve = read_curve(path, require_force=False)
    return protocols.from_samples(
        curve.t - curve.t[0],
        curve.x,
        {"protocol": "file", "file": str(path), "rows": int(curve.t.size)},
    )


def check_samples(duration: float, dt: float, corners: int, hint: str) -> None:
    """Refuse, before anything is allocated, a history of more than ``MAX_SAMPLES``.

    Args:
        duration: [s]; dt: sample period [s]; corners: of the depth path (samples
            whatever ``dt``); hint: what the user can change.
    """
    samples = duration / dt + corners
    if not (math.isfinite(samples) and samples <= MAX_SAMPLES):
        raise ValidityError(
            f"the protocol lasts {duration:.4g} s, {samples:.3g} samples at {_g(dt, 1e3)} ms: "
            f"more than the {MAX_SAMPLES:.3g} tissuesim records in one run ({hint})"
        )


def _g(value: float, factor: float) -> str:
    return f"{value * factor:.4g}"
