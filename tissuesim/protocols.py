"""Indentation histories: depth [m] sampled at times [s].

A history is piecewise linear between its samples (the simulator integrates
exactly that), starts from a relaxed, undeformed tissue, and reaches its first
sample's depth instantaneously (an ideal step when that depth is not zero).
Protocols are built from their corner points ("knots") so that every corner is
a sample; the knots are kept for closed-form solutions.
"""

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from tissuesim.curves import read_si_curve
from tissuesim.errors import ProtocolError


@dataclass(frozen=True, eq=False)
class History:
    """A sampled indentation history.

    Attributes:
        t: sample times [s], strictly increasing.
        x: depths [m] (positive = into the tissue).
        knots_t, knots_x: the corner points [s], [m] the history interpolates.
        description: protocol name and its SI settings, for summaries.
    """

    t: np.ndarray
    x: np.ndarray
    knots_t: np.ndarray
    knots_x: np.ndarray
    description: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        _check_series(self.t, self.x)

    @property
    def duration(self) -> float:
        """[s]"""
        return float(self.t[-1] - self.t[0])

    @staticmethod
    def from_knots(knots_t, knots_x, dt: float, description: dict | None = None) -> "History":
        """Sample a piecewise-linear path every ``dt`` [s], every knot included."""
        if not (math.isfinite(dt) and dt > 0):
            raise ProtocolError(f"time step must be finite and > 0, got {dt} s")
        kt = np.asarray(knots_t, dtype=float)
        kx = np.asarray(knots_x, dtype=float)
        _check_series(kt, kx)
        n = int(math.floor((kt[-1] - kt[0]) / dt + 1e-9))
        grid = kt[0] + dt * np.arange(n + 1)
        # drop grid points closer than dt/1000 to a knot: no sliver steps
        near = np.min(np.abs(grid[:, None] - kt[None, :]), axis=1) < 1e-3 * dt
        t = np.union1d(grid[~near], kt)
        x = np.interp(t, kt, kx)
        return History(t=t, x=x, knots_t=kt, knots_x=kx, description=description or {})


def _check_series(t: np.ndarray, x: np.ndarray) -> None:
    if t.ndim != 1 or t.shape != x.shape or t.size < 1:
        raise ProtocolError("time and depth must be 1-D arrays of the same, non-zero length")
    if not (np.all(np.isfinite(t)) and np.all(np.isfinite(x))):
        raise ProtocolError("time and depth must be finite (no NaN or inf)")
    if t.size > 1 and not np.all(np.diff(t) > 0):
        i = int(np.argmax(np.diff(t) <= 0))
        raise ProtocolError(
            f"time must increase strictly (sample {i + 1}: {t[i + 1]} s after {t[i]} s)"
        )


def _positive(name: str, value: float, unit: str) -> float:
    if not (math.isfinite(value) and value > 0):
        raise ProtocolError(f"{name} must be finite and > 0, got {value} {unit}")
    return float(value)


def _nonnegative(name: str, value: float, unit: str) -> float:
    if not (math.isfinite(value) and value >= 0):
        raise ProtocolError(f"{name} must be finite and >= 0, got {value} {unit}")
    return float(value)


def ideal_step(depth: float, hold: float, dt: float) -> History:
    """Instantaneous indentation to ``depth`` [m] at t = 0, held ``hold`` [s]."""
    depth = _positive("depth", depth, "m")
    hold = _positive("hold", hold, "s")
    return History.from_knots(
        [0.0, hold], [depth, depth], dt, {"protocol": "step", "depth_m": depth, "hold_s": hold}
    )


def ramp(depth: float, rate: float, dt: float) -> History:
    """Constant-rate indentation from rest to ``depth`` [m] at ``rate`` [m/s]."""
    return ramp_hold(depth, rate, 0.0, dt)


def ramp_hold(depth: float, rate: float, hold: float, dt: float) -> History:
    """Constant ``rate`` [m/s] to ``depth`` [m], then held for ``hold`` [s].

    The thesis's "non-ideal step" (section 4.1.2) is a fast ramp-and-hold.
    """
    depth = _positive("depth", depth, "m")
    rate = _positive("rate", rate, "m/s")
    hold = _nonnegative("hold", hold, "s")
    t_ramp = depth / rate
    kt, kx = [0.0, t_ramp], [0.0, depth]
    if hold > 0:
        kt.append(t_ramp + hold)
        kx.append(depth)
    name = "ramp-hold" if hold > 0 else "ramp"
    return History.from_knots(
        kt, kx, dt, {"protocol": name, "depth_m": depth, "rate_m_s": rate, "hold_s": hold}
    )


def cycles(depth: float, rate: float, n: int, dt: float, hold: float = 0.0) -> History:
    """``n`` triangular loading-unloading cycles 0 -> ``depth`` [m] -> 0 at ``rate`` [m/s].

    ``hold`` [s] is a dwell at full depth in every cycle, and at zero after the last.
    """
    depth = _positive("depth", depth, "m")
    rate = _positive("rate", rate, "m/s")
    hold = _nonnegative("hold", hold, "s")
    if not (isinstance(n, int) and n >= 1):
        raise ProtocolError(f"number of cycles must be an integer >= 1, got {n}")
    t_ramp = depth / rate
    kt, kx = [0.0], [0.0]
    for _ in range(n):
        kt.append(kt[-1] + t_ramp)
        kx.append(depth)
        if hold > 0:
            kt.append(kt[-1] + hold)
            kx.append(depth)
        kt.append(kt[-1] + t_ramp)
        kx.append(0.0)
    if hold > 0:
        kt.append(kt[-1] + hold)
        kx.append(0.0)
    return History.from_knots(
        kt,
        kx,
        dt,
        {"protocol": "cycle", "depth_m": depth, "rate_m_s": rate, "cycles": n, "hold_s": hold},
    )


def from_samples(t, x, description: dict | None = None) -> History:
    """A measured history used as it was sampled (every sample is a knot)."""
    t = np.asarray(t, dtype=float)
    x = np.asarray(x, dtype=float)
    return History(t=t, x=x, knots_t=t, knots_x=x, description=description or {"protocol": "file"})


def from_file(path: str | Path) -> History:
    """Read ``time_s,depth_m[,...]`` CSV (SI, header row) as a history.

    Raises:
        DataFileError: unreadable, missing columns, non-numeric values.
        ProtocolError: NaN, non-monotonic time.
    """
    curve = read_si_curve(path, require_force=False)
    return from_samples(
        curve.t - curve.t[0],
        curve.x,
        {"protocol": "file", "file": str(path), "rows": int(curve.t.size)},
    )
