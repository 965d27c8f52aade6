"""Sliding palpation: the probe slides along the raster's rows, at constant depth or force.

The path: travel lifted to the first row's start, press (a constant-rate ramp
from the surface, then a short hold), slide along the row, shift in contact
to the next row, slide back (serpentine), retract. Every leg is a
minimum-jerk move peaking at ``speed`` (no jump in acceleration: the PSM's
lateral servos ring otherwise). At constant depth the contact point follows
that path exactly (kinematic indenter) or by IK plan (the PSM,
:class:`~tissuesim.drivers.planned_arm.PlannedArmDriver`); at constant force
the depth comes from the thesis's chapter 5 controller
(:class:`~tissuesim.drivers.sliding.SlidingForceDriver`), whose reference
element is the base tissue over the area the probe presses at the target
force (:func:`reference_area`).

The map: each row's samples binned at the raster's columns (bins one
``spacing`` wide), stiffness = mean force reading / mean contact depth per
bin. A sliding probe's footprint is not a static one (the nodes ahead are
being pressed, those behind recover on their own); the footprint moment of
the initial press stands in for it (exact for an elastic tissue; the liver's
slowest relaxation, 385 s, makes it nearly so), and the serpentine's
alternating directions cancel the lag of the centre to first order.
"""

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq

from tissuesim import detection
from tissuesim.curves import Curve
from tissuesim.drivers.kinematic import KinematicDriver
from tissuesim.drivers.path import ContactPath
from tissuesim.drivers.phases import ScanPhase
from tissuesim.drivers.planned_arm import PlannedArmDriver
from tissuesim.drivers.raster import site_for_touch
from tissuesim.drivers.sliding import SlidingForceDriver
from tissuesim.errors import ParameterError, ProtocolError
from tissuesim.indenters import Indenter
from tissuesim.rheology import NonlinearWiechert
from tissuesim.rheology.kernel import spring_force
from tissuesim.scan.raster import (
    HOLD_START,
    ScanJob,
    ScanResult,
    footprint,
    probe_depth,
    tissue_network,
    travel_defaults,
)
from tissuesim.scan.sensor import MeasuredForce
from tissuesim.sensors import Column, Sensor
from tissuesim.session import Session
from tissuesim.tissue.maps import TissueMap

"""Phase codes beyond the raster's (0 travel, 1 press, 2 hold, 3 retract, 4 done): sliding
along a row, shifting to the next row, the force controller ramping up or down."""

FORCE_RAMP = 0.5
"""[s] time over which the desired force rises to the target at the start (and falls at
the end) of a constant-force scan."""


@dataclass(frozen=True)
class SlidingScan(ScanJob):
    """One sliding scan (SI), on the fields of :class:`~tissuesim.scan.raster.ScanJob`:
    the raster's rows are slid along, its columns bin the map; ``depth`` / ``force`` is
    held constant (one of them); ``max_depth`` is the deepest the force controller may
    go (a limit on its command).

    Attributes:
        speed: peak sliding speed [m/s].
    """

    speed: float = 5e-3

    def __post_init__(self) -> None:
        super().__post_init__()
        if (self.depth is None) == (self.force is None):
            raise ProtocolError("a sliding scan holds a depth or a force: give one of them")
        for name in ("speed", "rate", "lift", "max_depth", "retract_rate", "travel_speed"):
            v = getattr(self, name)
            if v is not None and not (math.isfinite(v) and v > 0):
                raise ProtocolError(f"sliding scan {name} must be > 0, got {v}")
        for name in ("hold", "settle"):
            v = getattr(self, name)
            if v is not None and not (math.isfinite(v) and v >= 0):
                raise ProtocolError(f"sliding scan {name} must be >= 0 s, got {v}")
        if self.depth is not None and not (math.isfinite(self.depth) and self.depth > 0):
            raise ProtocolError(f"the depth must be > 0 m, got {self.depth}")
        if self.force is not None and not (math.isfinite(self.force) and self.force > 0):
            raise ProtocolError(f"the force must be > 0 N, got {self.force}")


class Schedule(Sensor):
    """The scan's row (``scan_point``) and phase at every step, from the planned path."""

    columns = (
        Column("scan_point", "1", "scan/point", "row being slid along"),
        Column("scan_phase", "1", "scan/phase", ScanPhase.legend()),
    )

    def __init__(self, row: np.ndarray, phase: np.ndarray):
        self.row, self.phase = row, phase

    def read(self, session: Session, out) -> None:
        out[0], out[1] = self.row[session.k], self.phase[session.k]


# -------------------------------------------------------------------- path
def _min_jerk(a: np.ndarray, b: np.ndarray, speed: float, dt: float) -> np.ndarray:
    """Samples (excluding ``a``) of a minimum-jerk move from ``a`` to ``b`` [m] peaking at
    ``speed`` [m/s], every ``dt`` [s]."""
    T = max(1.875 * float(np.linalg.norm(b - a)) / speed, 10 * dt)
    x = np.arange(1, math.ceil(T / dt) + 1) * dt / T
    x = np.minimum(x, 1.0)
    w = x**3 * (10.0 + x * (6.0 * x - 15.0))
    return a + w[:, None] * (b - a)


def _linear(a: np.ndarray, b: np.ndarray, rate: float, dt: float) -> np.ndarray:
    n = max(math.ceil(float(np.linalg.norm(b - a)) / (rate * dt)), 1)
    return a + (np.arange(1, n + 1) / n)[:, None] * (b - a)


def plan_path(job: SlidingScan, dt: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The scan's legs sampled every ``dt`` [s]: base path (world, z: lifted height or the
    surface, minus the depth at constant depth) [m] ``(N + 1, 3)``, row ``(N + 1,)`` and
    phase ``(N + 1,)`` of every sample."""
    travel_speed, settle, retract = travel_defaults(job)
    c = np.array([*job.scene.patch_center, 0.0])
    pts = job.points().reshape(job.rows, job.cols, 2)
    sink = job.depth if job.depth is not None else 0.0  # a force scan's depth is the loop's
    legs: list[tuple[np.ndarray, int, int]] = []
    here = np.array([*job.scene.patch_center, job.scene.clearance])

    def go(samples, row, phase):
        nonlocal here
        legs.append((samples, row, phase))
        here = samples[-1]

    first = c + [*pts[0, 0], 0.0]
    go(_min_jerk(here, first + [0, 0, job.lift], travel_speed, dt), 0, ScanPhase.TRAVEL)
    n_settle = math.ceil(settle / dt)
    if n_settle:
        go(np.repeat(here[None], n_settle, axis=0), 0, ScanPhase.TRAVEL)
    go(_linear(here, first - [0, 0, sink], job.rate, dt), 0, ScanPhase.PRESS)
    if job.force is not None:
        go(np.repeat(here[None], math.ceil(FORCE_RAMP / dt), axis=0), 0, ScanPhase.FORCE_RAMP)
    if job.hold > 0:
        go(np.repeat(here[None], math.ceil(job.hold / dt), axis=0), 0, ScanPhase.HOLD)
    for r in range(job.rows):
        row = pts[r] if r % 2 == 0 else pts[r, ::-1]
        end = c + [*row[-1], -sink]
        go(_min_jerk(here, end, job.speed, dt), r, ScanPhase.SLIDE)
        if r + 1 < job.rows:
            nxt = pts[r + 1, -1] if r % 2 == 0 else pts[r + 1, 0]
            go(_min_jerk(here, c + [*nxt, -sink], job.speed, dt), r, ScanPhase.SHIFT)
    if job.force is not None:
        ramp = np.repeat(here[None], math.ceil(FORCE_RAMP / dt), axis=0)
        go(ramp, job.rows - 1, ScanPhase.FORCE_RAMP)
    go(
        _linear(here, here * [1, 1, 0] + [0, 0, job.lift], retract, dt),
        job.rows - 1,
        ScanPhase.RETRACT,
    )
    start = np.array([*job.scene.patch_center, job.scene.clearance])
    p = np.vstack([start[None], *[s for s, _, _ in legs]])
    row = np.concatenate([[0], *[np.full(len(s), r) for s, r, _ in legs]])
    phase = np.concatenate([[ScanPhase.TRAVEL], *[np.full(len(s), ph) for s, _, ph in legs]])
    return p, row, phase


def _runs(mask: np.ndarray) -> list[np.ndarray]:
    """Indices of each run of True in ``mask``."""
    idx = np.flatnonzero(mask)
    return np.split(idx, np.flatnonzero(np.diff(idx) > 1) + 1) if idx.size else []


# --------------------------------------------------------------- control
def reference_area(
    specific: NonlinearWiechert, indenter: Indenter, force: float, patch: tuple[float, float]
) -> float:
    """The area [m^2] over which the base's element, scaled, carries ``force`` [N] at the
    depth the probe reaches with it: the controller's reference element.

    Sphere of radius ``R`` on the surface-element tissue at depth ``d`` (unrelaxed
    springs, each node its own element): ``F(d) = 2 pi int_0^d f(u) (R - d + u) du``
    (``f`` the specific force of all springs, per m^2); the area is ``F / f(d)`` at
    the ``d`` where ``F(d) = force``. A flat punch presses its face (the patch, if
    smaller).
    """
    net = specific.network()
    ks = np.concatenate([net.k0, net.k[:, 0]])
    kappas = np.concatenate([net.kappa0, net.kappa[:, 0]])

    def f(u):
        u = np.atleast_1d(u)
        return spring_force(ks[:, None], kappas[:, None], u[None, :]).sum(axis=0)

    if indenter.kind != "sphere":
        face = indenter.size**2 if indenter.kind == "flat" else indenter.size * patch[1]
        return float(min(face, patch[0] * patch[1]))
    R = indenter.size

    def F(d):
        u = np.linspace(0.0, d, 401)
        return 2 * math.pi * np.trapezoid(f(u) * (R - d + u), u)

    if F(R) < force:
        raise ParameterError(
            "force",
            f"a {R * 1e3:g} mm sphere cannot press {force:g} N into this tissue within its radius",
        )
    d = brentq(lambda x: F(x) - force, 1e-9, R, xtol=1e-12)
    return float(force / f(d)[0])


def design_controller(ref: NonlinearWiechert, max_depth: float):
    """TP model and PDC gains for ``ref``'s c0 range over depths 0..``max_depth`` [m]."""
    from tissuesim.control import pdc, qlpv, tp

    model = tp.transform(qlpv.force_error_system, [qlpv.c0_domain(ref, max_depth)])
    return model, pdc.design([(S[:, :1], S[:, 1:]) for S in model.vertices()])


# -------------------------------------------------------------------- run
class SlidingRun:
    """A sliding scan ready to run (its session, path and driver; for a constant force
    the controller is designed here, about 1.5 s)."""

    def __init__(self, job: SlidingScan):
        spec = job.scene
        self.job = job
        self.session = session = Session(spec, tissue_network(job.tissue, spec.grid))
        dt = session.timestep
        p, row, phase = plan_path(job, dt)
        t = dt * np.arange(p.shape[0])
        sensor = MeasuredForce(job.sensor, np.random.default_rng(job.seed))
        schedule = Schedule(row, phase)
        if spec.arm != "mocap":  # the sphere's lowest point follows the path (tilted shaft)
            rcm = session.scene.T_world_base[:3, 3]
            p = np.array([site_for_touch(x, rcm, spec.indenter) for x in p])
        if job.depth is not None:
            path = ContactPath(t, p)
            self.driver = KinematicDriver(path) if spec.arm == "mocap" else PlannedArmDriver(path)
            self.sensors = session.default_sensors(self.driver) + [sensor, schedule]
            return
        base = job.tissue.base if isinstance(job.tissue, TissueMap) else job.tissue
        if not isinstance(base, NonlinearWiechert):
            raise ParameterError(
                "tissue",
                "a constant-force scan needs a nonlinear-wiechert "
                "tissue (the chapter 5 controller's model)",
            )
        ref = base.scaled(reference_area(base, spec.indenter, job.force, spec.grid.size))
        tp_model, gains = design_controller(ref, job.max_depth)
        on_force = (ScanPhase.HOLD, ScanPhase.SLIDE, ScanPhase.SHIFT)
        f_desired = np.where(np.isin(phase, on_force), job.force, 0.0)
        blocks = _runs(phase == ScanPhase.FORCE_RAMP)  # the force rises in the first, falls last
        for block, rising in ((blocks[0], True), (blocks[-1], False)):
            up = np.arange(1, block.size + 1) / block.size
            f_desired[block] = job.force * (up if rising else 1.0 - up)
        engaged = np.isin(phase, (ScanPhase.FORCE_RAMP, *on_force))
        self.driver = SlidingForceDriver(
            t,
            p,
            engaged,
            f_desired,
            ref,
            tp_model,
            gains,
            sensor,
            (schedule,),
            max_depth=job.max_depth,
        )
        self.sensors = None

    @property
    def steps(self) -> int:
        return self.driver.t.size - 1

    def run(self, progress=None, stream=None, frames_every: int = 0) -> ScanResult:
        """See :meth:`Session.run` for the arguments."""
        job = self.job
        rec = self.session.run(
            self.driver,
            sensors=self.sensors,
            frames_every=frames_every,
            progress=progress,
            stream=stream,
        )
        return _result(rec, job)


def run_sliding(job: SlidingScan, **kw) -> ScanResult:
    """Run ``job`` (keywords: :meth:`SlidingRun.run`)."""
    return SlidingRun(job).run(**kw)


def _result(rec, job: SlidingScan) -> ScanResult:
    pts = job.points()
    n = pts.shape[0]
    point, phase = rec["scan_point"], rec["scan_phase"]
    probe = probe_depth(rec, rec.scene)
    depth, force = -probe[:, 2], rec["force_measured_N"]
    x = probe[:, 0] - job.scene.patch_center[0]
    F, d, se = np.full(n, np.nan), np.full(n, np.nan), np.zeros(n)
    for j in range(n):
        r = j // job.cols
        here = (point == r) & (phase == ScanPhase.SLIDE) & (np.abs(x - pts[j, 0]) < job.spacing / 2)
        if here.sum() < 2:
            continue
        F[j], d[j] = force[here].mean(), depth[here].mean()
        se[j] = force[here].std(ddof=1) / math.sqrt(here.sum())
    press = (phase == ScanPhase.PRESS) & (depth > 0)
    S = F / d
    start = force[phase == ScanPhase.HOLD][:HOLD_START]
    fp = footprint(job.scene.indenter, job.depth, [(depth[press], force[press], start)])
    m = detection.StiffnessMap(
        pts[:, 0], pts[:, 1], S, se / d, d, F, (job.rows, job.cols), (job.spacing, job.spacing), fp
    )
    limited = np.zeros(n, dtype=bool)  # a force scan that hit its depth limit there
    if job.force is not None:
        limited = np.nan_to_num(d) >= 0.99 * job.max_depth
    press_all = np.isin(phase, (ScanPhase.PRESS, ScanPhase.HOLD)) & (depth >= 0)
    t = rec.t[press_all]
    curve = Curve(t - t[0], depth[press_all], force[press_all], "initial press") if t.size else None
    return ScanResult(rec, m, [curve], limited, job)
