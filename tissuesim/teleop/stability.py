"""Judging a teleoperated palpation: stable, passive, transparent; and delay sweeps.

- **Stable**: after the press, the hold settles. Over the last second of the
  hold (or its second half, if shorter) the slave's force swings by less
  than :data:`SWING_LIMIT` of its mean, and nothing diverged (finite state,
  the handle not against its stop). The hold is the operator model's own
  (its ``hold`` phase); an external master has no phases, so its hold is
  read from the session that took place: the longest stretch of at least
  :data:`MIN_HOLD` in contact with the slave's target moving slower than
  :data:`HOLD_SPEED`. No hold at all (no client, never in contact, no pause):
  ``stable`` is None, not judged, unless the run diverged. A loop whose delay has destroyed its
  damping bounces instead: the tool leaves the tissue and hits it again and
  the swing reaches 100 % and more.
- **Chatter**: the same swing of the force on the operator's hand. A
  passivity controller can leave the slave steady and still switch the
  master's force on and off (it cuts the force whenever the hand moves back
  with no energy budget left); that is a loss of transparency, not of
  stability, and is reported apart.
- **Passive**: the teleoperator's observed network energy
  (:mod:`tissuesim.teleop.passivity`) never falls below ``-PASSIVITY_SLACK``
  times the energy the operator put in: it never generated energy. For the
  model-mediated architecture the question does not apply (None): its master
  port feeds the local model, not the channel.
- **Force error** (transparency): the force felt at a master position minus
  the force the slave measured when it reached that position (the master's
  target at tick ``k`` reaches the tissue ``d_fwd`` ticks later), over the
  samples in contact; RMS and largest, in newtons at the slave's scale and
  relative to the peak force.
- **Tracking**: the slave's depth against the master's scaled target at the
  same alignment.
"""

import math
from dataclasses import asdict, dataclass

import numpy as np

from tissuesim.teleop.experiment import Setup
from tissuesim.teleop.loop import PHASES, Teleoperation, Trace

SWING_LIMIT = 0.5
"""Largest peak-to-peak swing of the hold force, relative to its mean, of a stable hold."""

PASSIVITY_SLACK = 1e-4
"""Negative network energy tolerated, relative to the operator's input: the sampled observer's
own error. Without delay it shows up to 1.4e-6 of the operator's energy (the force comes one
tick late from a quantised sensor; Table 6.1 sample D), while 1 ms of delay already makes
3.6e-3 (measured)."""

SETTLE = 1.0
"""[s] the end of the hold that is judged."""

HOLD_SPEED = 1e-3
"""[m/s] an external master holds while the slave's target moves slower than this (a
thirtieth of a millimetre per tick at the default x30 scale is the master moving 30 mm/s:
a hand holding still moves far less)."""

MIN_HOLD = 0.2
"""[s] the shortest still stretch in contact taken as an external master's hold."""

SWEEP_DELAYS = (0.0, 0.001, 0.002, 0.005, 0.01, 0.02, 0.05, 0.1, 0.2, 0.3, 0.5)
"""[s] one-way delays of the standard sweep (0-500 ms; humans tolerate 300-500 ms, thesis
section 1.2)."""


@dataclass(frozen=True)
class Assessment:
    """How one run went (SI; forces at the slave's scale, energies in J at the slave).

    Attributes:
        delay: one-way delay [s].
        stable, passive: see the module (``stable`` None: no hold to judge; ``passive``
            None: does not apply).
        judged_s: length of the judged window [s] (0: none).
        swing: peak-to-peak / mean of the slave's hold force over the judged window
            (NaN: no window).
        chatter: the same for the force on the operator's hand.
        min_network_energy: the lowest network energy [J] (negative: generated).
        operator_energy: energy the operator put in through the master port [J].
        peak_force: largest slave force [N].
        force_error_rms, force_error_max: [N]; force_error_relative: RMS / peak force.
        tracking_error_max: largest |slave depth - target| [m] in contact.
        hold_depth: mean slave depth over the judged window [m].
        hold_force: mean slave force over the judged window [N].
    """

    delay: float
    stable: bool | None
    passive: bool | None
    judged_s: float
    swing: float
    chatter: float
    min_network_energy: float
    operator_energy: float
    peak_force: float
    force_error_rms: float
    force_error_max: float
    force_error_relative: float
    tracking_error_max: float
    hold_depth: float
    hold_force: float

    def as_dict(self) -> dict:
        return asdict(self)


def hold_window(trace: Trace, dt: float, phases: bool = True) -> np.ndarray:
    """Indices of the judged end of the (first) hold; empty if there was no hold.
    ``phases``: the master records its phases (the operator model); otherwise the hold
    is the longest still stretch in contact (see the module)."""
    if phases:
        idx = np.flatnonzero(trace["phase"] == PHASES.index("hold"))
        if idx.size == 0:
            return idx
        ends = np.flatnonzero(np.diff(idx) > 1)
        first = idx[: ends[0] + 1] if ends.size else idx
    else:
        first = _still_in_contact(trace, dt)
    keep = min(int(round(SETTLE / dt)), first.size // 2)
    return first[first.size - keep :]


def _still_in_contact(trace: Trace, dt: float) -> np.ndarray:
    """The longest run of ticks (at least :data:`MIN_HOLD`) at which the slave touched and
    its target moved slower than :data:`HOLD_SPEED`; empty if none."""
    target = trace["slave_target_m"]
    still = np.zeros(target.size, dtype=bool)
    still[1:] = np.abs(np.diff(target)) <= HOLD_SPEED * dt
    still &= trace["slave_force_N"] > 0
    edges = np.flatnonzero(np.diff(np.concatenate(([0], still.astype(np.int8), [0]))))
    starts, stops = edges[::2], edges[1::2]
    if starts.size == 0:
        return np.zeros(0, dtype=np.int64)
    i = int(np.argmax(stops - starts))
    if (stops[i] - starts[i]) * dt < MIN_HOLD:
        return np.zeros(0, dtype=np.int64)
    return np.arange(starts[i], stops[i])


def assess(loop: Teleoperation, trace: Trace | None = None) -> Assessment:
    """Judge a finished run of ``loop``."""
    tr = trace if trace is not None else loop.trace
    s, dt = tr.series, loop.dt
    delay = loop.forward.spec.delay
    shift = int(round(delay / dt))
    fs = loop.scaling.force_scale
    finite = all(np.all(np.isfinite(a)) for a in s.values())
    against_stop = bool(np.any(np.abs(s["master_travel_m"]) >= loop.device.spec.travel))
    win = hold_window(tr, dt, phases=getattr(loop.master, "has_phases", True))
    swing, chatter = _swing(s["slave_force_N"], win), _swing(s["master_force_N"], win)
    if win.size:
        hold_depth = float(np.mean(s["slave_depth_m"][win]))
        hold_force = float(np.mean(s["slave_force_N"][win]))
    else:
        hold_depth = hold_force = math.nan
    energy = tr.network_energy
    e_op = float(s["master_energy_in_J"][-1])
    min_e = float(energy.min())
    # felt at tick k (depth at the start of tick k, sent at k - 1) vs measured at k - 1 + shift
    n = tr.t.size
    k = np.arange(1, min(n - 1, n - shift) + 1)
    rendered = s["master_request_N"][k] / fs
    measured = s["slave_force_N"][k - 1 + shift]
    touch = (rendered > 0) | (measured > 0)
    err = (rendered - measured)[touch]
    peak = float(np.max(s["slave_force_N"])) if n else 0.0
    rms = float(np.sqrt(np.mean(err**2))) if err.size else 0.0
    target = s["slave_target_m"][k - 1]
    depth = s["slave_depth_m"][k - 1 + shift]
    track = np.abs(depth - target)[touch]
    return Assessment(
        delay=delay,
        stable=False
        if not finite or against_stop
        else (None if win.size == 0 else bool(swing <= SWING_LIMIT)),
        passive=None
        if loop.arch.name == "model"
        else bool(min_e >= -PASSIVITY_SLACK * max(e_op, 1e-12)),
        judged_s=win.size * dt,
        swing=swing,
        chatter=chatter,
        min_network_energy=min_e,
        operator_energy=e_op,
        peak_force=peak,
        force_error_rms=rms,
        force_error_max=float(np.max(np.abs(err))) if err.size else 0.0,
        force_error_relative=rms / peak if peak > 0 else 0.0,
        tracking_error_max=float(track.max()) if track.size else 0.0,
        hold_depth=hold_depth,
        hold_force=hold_force,
    )


def _swing(force: np.ndarray, window: np.ndarray) -> float:
    """Peak-to-peak over mean of ``force`` in ``window`` (NaN: no window; inf: no force)."""
    if window.size == 0:
        return math.nan
    mean = float(np.mean(force[window]))
    return float(np.ptp(force[window]) / mean) if mean > 0 else math.inf


def run_and_assess(setup: Setup) -> Assessment:
    """Run ``setup`` on the lumped slave and judge it."""
    loop, trace = setup.run()
    return assess(loop, trace)


def delay_sweep(setup: Setup, delays=SWEEP_DELAYS) -> list[Assessment]:
    """``setup`` at every one-way delay [s] of ``delays`` (lumped slave)."""
    return [run_and_assess(setup.with_delay(d)) for d in delays]


@dataclass(frozen=True)
class Margin:
    """Delays [s] bracketing a loss: ``last_ok`` is the largest found fine, ``first_bad``
    the smallest found not (None: fine up to ``searched_to``)."""

    last_ok: float | None
    first_bad: float | None
    searched_to: float

    def as_dict(self) -> dict:
        return asdict(self)


def margin(
    setup: Setup, criterion: str = "stable", upto: float = 0.5, resolution: float = 0.001
) -> Margin:
    """The first delay (to ``resolution`` [s]) at which ``criterion`` (``stable`` or
    ``passive``) fails, by a scan of :data:`SWEEP_DELAYS` up to ``upto`` [s] and a
    bisection between the last fine and the first failing point of the scan."""
    good = lambda d: getattr(run_and_assess(setup.with_delay(d)), criterion)  # noqa: E731
    grid = [d for d in SWEEP_DELAYS if d <= upto] + ([upto] if upto not in SWEEP_DELAYS else [])
    last_ok = None
    for d in grid:
        if good(d):
            last_ok = d
            continue
        if last_ok is None:
            return Margin(None, d, upto)
        lo, hi = last_ok, d
        while hi - lo > resolution * 1.0001:
            mid = round((lo + hi) / 2 / resolution) * resolution
            if mid <= lo or mid >= hi:
                break
            lo, hi = (mid, hi) if good(mid) else (lo, mid)
        return Margin(lo, hi, upto)
    return Margin(last_ok, None, upto)
