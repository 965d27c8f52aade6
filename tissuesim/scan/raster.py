"""Raster palpation: a grid of indentations and the stiffness map they give.

:class:`RasterScan` is the job (scene, tissue or tissue map, raster, target,
sensor); :func:`run_raster` runs it in one :class:`~tissuesim.session.Session`
with a :class:`~tissuesim.drivers.raster.RasterDriver` and turns the recording
into a :class:`~tissuesim.detection.StiffnessMap`: per point, the mean force
reading over the hold over the mean contact-point depth there. The probe's
footprint for the moment analysis comes from the scan itself: the mean
force-depth ramp of the softer half of the points (the background) for a
sphere, the face for a flat punch.
"""

import math
from dataclasses import dataclass, field

import numpy as np

from tissuesim import detection
from tissuesim.curves import Curve
from tissuesim.drivers.phases import ScanPhase
from tissuesim.drivers.raster import RasterDriver, RasterPlan, probe_point
from tissuesim.errors import ProtocolError
from tissuesim.rheology import ModelParams, Network
from tissuesim.scan.sensor import IDEAL_SENSOR, ForceSensorModel, MeasuredForce
from tissuesim.scene import SceneSpec
from tissuesim.session import Recording, Session
from tissuesim.tissue.maps import TissueMap

TRAVEL = {"mocap": (0.05, 0.0, 0.05), "arm": (0.01, 0.1, 0.02)}
"""Default (travel speed [m/s], settling time [s], retract rate [m/s]) of the kinematic
indenter (no dynamics to excite) and of an arm (its lateral servos ring after a fast
move; it lags a sudden 50 mm/s lift by 0.2 mm)."""


def travel_defaults(job) -> tuple[float, float, float]:
    """A scan's (travel speed [m/s], settling time [s], retract rate [m/s]): its own, or
    :data:`TRAVEL`'s for its arm."""
    own = (job.travel_speed, job.settle, job.retract_rate)
    default = TRAVEL["mocap" if job.scene.arm == "mocap" else "arm"]
    return tuple(d if v is None else v for v, d in zip(own, default, strict=True))


def raster_points(
    cols: int, rows: int, spacing: float, center: tuple[float, float] = (0.0, 0.0)
) -> np.ndarray:
    """A ``rows`` x ``cols`` raster of points ``spacing`` [m] apart around ``center`` [m]:
    ``(rows * cols, 2)``, row-major (rows along y, x fastest)."""
    if cols < 1 or rows < 1:
        raise ProtocolError(f"a raster needs at least 1 x 1 points, got {cols} x {rows}")
    if not (math.isfinite(spacing) and spacing > 0):
        raise ProtocolError(f"the raster spacing must be > 0, got {spacing} m")
    xs = center[0] + (np.arange(cols) - (cols - 1) / 2) * spacing
    ys = center[1] + (np.arange(rows) - (rows - 1) / 2) * spacing
    gx, gy = np.meshgrid(xs, ys)
    return np.column_stack([gx.ravel(), gy.ravel()])


def serpentine(cols: int, rows: int) -> np.ndarray:
    """Scan order of a row-major raster: every other row backwards (no long returns)."""
    idx = np.arange(rows * cols).reshape(rows, cols)
    idx[1::2] = idx[1::2, ::-1]
    return idx.ravel()


def check_probe(scene: SceneSpec, deepest: float) -> None:
    """Refuse a press deeper than a sphere's radius (its shape ends at the equator)."""
    ind = scene.indenter
    if ind.kind == "sphere" and deepest > ind.size * (1 + 1e-9):
        raise ProtocolError(
            f"a {ind.size * 1e3:g} mm sphere cannot press {deepest * 1e3:g} mm deep (beyond "
            "its radius); use a larger sphere or a shallower target (or max depth)"
        )


def tissue_network(tissue, grid) -> ModelParams | Network:
    """What a session takes: a map becomes its per-node network on ``grid``."""
    return tissue.network(grid) if isinstance(tissue, TissueMap) else tissue


@dataclass(frozen=True)
class ScanJob:
    """What every scan has (SI): where it scans, what it presses with, how it moves.

    Attributes:
        scene: arm (``mocap`` or ``psm``), indenter, grid; its clearance is where the
            tip starts (above the patch centre).
        tissue: specific (per m^2) parameters, a per-node network or a tissue map.
        cols, rows, spacing: the raster [m], centred on the patch centre + ``offset``.
        depth / force: the target (one of them) [m] / [N].
        rate, hold, lift, travel_speed, retract_rate, max_depth, settle: see
            :class:`~tissuesim.drivers.raster.RasterPlan`; ``travel_speed``, ``settle``
            and ``retract_rate`` default to :data:`TRAVEL` by arm (the PSM's lateral
            servos ring after a fast move: 0.4 mm at 20 mm/s, still 0.3 mm 0.1 s later;
            0.06 mm at 10 mm/s after 0.1 s).
        sensor: the force sensor model; seed: its noise generator's seed.
        offset: raster centre relative to the patch centre [m].
    """

    scene: SceneSpec
    tissue: ModelParams | Network | TissueMap
    cols: int = 9
    rows: int = 9
    spacing: float = 1.5e-3
    depth: float | None = 3e-3
    force: float | None = None
    rate: float = 750e-3 / 60
    hold: float = 0.2
    lift: float = 5e-4
    travel_speed: float | None = None
    retract_rate: float | None = None
    max_depth: float = 4e-3
    settle: float | None = None
    sensor: ForceSensorModel = field(default_factory=lambda: IDEAL_SENSOR)
    seed: int = 0
    offset: tuple[float, float] = (0.0, 0.0)

    def __post_init__(self) -> None:
        if self.scene.grid is None:
            raise ProtocolError("a scan needs a tissue grid (SceneSpec.grid)")
        if self.scene.arm not in ("mocap", "psm"):
            raise ProtocolError("a scan drives 'mocap' or 'psm'")
        half = np.asarray(self.scene.grid.size) / 2
        if np.any(np.abs(self.points()) > half):
            raise ProtocolError(
                f"the raster ({self.cols} x {self.rows} points, {self.spacing * 1e3:g} mm "
                f"apart) reaches beyond the {2e3 * half[0]:g} x {2e3 * half[1]:g} mm patch"
            )
        check_probe(self.scene, self.depth if self.depth is not None else self.max_depth)

    def points(self) -> np.ndarray:
        """Scan points relative to the patch centre [m], row-major."""
        return raster_points(self.cols, self.rows, self.spacing, self.offset)


@dataclass(frozen=True)
class RasterScan(ScanJob):
    """One raster scan: a ramp-hold press to the target at every point (see
    :class:`ScanJob`)."""

    def __post_init__(self) -> None:
        super().__post_init__()
        self.plan(self.scene.patch_center)  # validates the target and rates

    def plan(self, center) -> RasterPlan:
        order = serpentine(self.cols, self.rows)
        speed, settle, retract = travel_defaults(self)
        return RasterPlan(
            self.points()[order] + np.asarray(center),
            self.depth,
            self.force,
            self.rate,
            self.hold,
            self.lift,
            speed,
            retract,
            self.max_depth,
            settle,
        )


@dataclass(eq=False)
class ScanResult:
    """A scan's recording and what it gives.

    Attributes:
        recording: every physics step (``force_measured_N`` the sensor reading,
            ``scan_point``/``scan_phase`` where the scan was).
        map: the stiffness map.
        curves: per map point, its press as a force curve (time from the press start
            [s], contact-point depth [m], force reading [N]), or None.
        reached_max: per map point, a force target that hit ``max_depth`` first.
        job: the scan.
    """

    recording: Recording
    map: detection.StiffnessMap
    curves: list
    reached_max: np.ndarray
    job: object


class RasterRun:
    """A raster scan ready to run: its session and driver, so that its length is known
    (``steps``) before it runs."""

    def __init__(self, job: RasterScan):
        spec = job.scene
        self.job = job
        self.session = Session(spec, tissue_network(job.tissue, spec.grid))
        sensor = MeasuredForce(job.sensor, np.random.default_rng(job.seed))
        self.driver = RasterDriver(
            job.plan(spec.patch_center), self.session.scene, self.session.timestep, sensor
        )

    @property
    def steps(self) -> int:
        return self.driver.t.size - 1

    def run(self, progress=None, stream=None, frames_every: int = 0) -> ScanResult:
        """See :meth:`Session.run` for the arguments."""
        job = self.job
        rec = self.session.run(
            self.driver, frames_every=frames_every, progress=progress, stream=stream
        )
        order = serpentine(job.cols, job.rows)
        reached = np.empty(order.size, dtype=bool)
        reached[order] = self.driver.reached_max
        return _result(rec, job, order, reached)


def run_raster(job: RasterScan, **kw) -> ScanResult:
    """Run ``job`` (keywords: :meth:`RasterRun.run`)."""
    return RasterRun(job).run(**kw)


def remeasure(result: ScanResult, sensor: ForceSensorModel, seed: int) -> ScanResult:
    """The same depth-target raster read through another sensor or noise realisation: the
    true force (:func:`~tissuesim.scan.sensor.true_force`, recorded) through ``sensor``
    seeded with ``seed``, exactly what a run with them records (one draw per step, in
    order). Valid because a depth target's motion does not depend on the readings; a
    force target's does (its trigger), so it is refused."""
    job = result.job
    if not isinstance(job, RasterScan) or job.depth is None:
        raise ProtocolError("only a depth-target raster can be read again with another sensor")
    rec = result.recording
    true = rec["arm_force_N"] if job.scene.arm != "mocap" else rec["contact_force_N"]
    values = rec.values.copy()
    j = rec.columns.index(next(c for c in rec.columns if c.name == "force_measured_N"))
    values[:, j] = true if sensor.ideal else sensor.measure(true, np.random.default_rng(seed))
    again = Recording(
        rec.t,
        values,
        rec.columns,
        rec.frames_t,
        rec.frames,
        rec.wall_time_s,
        rec.steps,
        rec.step_seconds,
        rec.timestep,
        rec.scene,
    )
    order = serpentine(job.cols, job.rows)
    return _result(again, job, order, result.reached_max)


def probe_depth(rec: Recording, scene) -> np.ndarray:
    """The probe's lowest point [m] ``(T, 3)`` at every sample (world): the contact-point
    site, or for the PSM's sphere its tilted lowest point
    (:func:`~tissuesim.drivers.raster.probe_point`)."""
    tip = np.column_stack([rec[f"tip_{a}_m"] for a in "xyz"])
    rcm = scene.T_world_base[:3, 3] if scene.arm is not None else None
    return probe_point(tip, rcm, scene.spec.indenter)


def _result(rec: Recording, job: RasterScan, order: np.ndarray, reached) -> ScanResult:
    pts = job.points()
    n = pts.shape[0]
    point, phase = rec["scan_point"], rec["scan_phase"]
    probe = probe_depth(rec, rec.scene)
    depth, force = -probe[:, 2], rec["force_measured_N"]
    at = pts.copy()  # where the probe held (an arm's tip settles near its plan)
    F, d, se = np.full(n, np.nan), np.full(n, np.nan), np.zeros(n)
    curves, ramps = [None] * n, [None] * n
    by_point = np.argsort(point, kind="stable")  # each point's samples, in time order
    bounds = np.searchsorted(point[by_point], np.arange(n + 1))
    for j_scan, j in enumerate(order):
        idx = by_point[bounds[j_scan] : bounds[j_scan + 1]]
        ph, x, f = phase[idx], depth[idx], force[idx]
        hold = ph == ScanPhase.HOLD
        if not hold.any():
            continue
        F[j], d[j] = f[hold].mean(), x[hold].mean()
        at[j] = probe[idx[hold], :2].mean(axis=0) - np.asarray(job.scene.patch_center)
        se[j] = f[hold].std(ddof=1) / math.sqrt(hold.sum()) if hold.sum() > 1 else 0.0
        press = (ph >= ScanPhase.PRESS) & (ph <= ScanPhase.RETRACT) & (x >= 0)
        t = rec.t[idx[press]]
        curves[j] = Curve(t - t[0], x[press], f[press], f"point {j}")
        ramp = (ph == ScanPhase.PRESS) & (x > 0)
        ramps[j] = (x[ramp], f[ramp], f[hold][:HOLD_START])
    S = F / d
    soft = np.flatnonzero(np.isfinite(S) & (S <= np.nanmedian(S)))  # the background
    fp = footprint(job.scene.indenter, job.depth, [ramps[j] for j in soft])
    m = detection.StiffnessMap(
        at[:, 0], at[:, 1], S, se / d, d, F, (job.rows, job.cols), (job.spacing, job.spacing), fp
    )
    return ScanResult(rec, m, curves, reached, job)


HOLD_START = 10
"""Samples (10 ms) at the start of a hold whose mean force stands for the ramp's last one:
the ramp's end is a single noisy reading (with the thesis's sensor the footprint moment
then spread by 4.0 % over noise seeds, 3.2 % with these), and the liver relaxes by less
than 1e-4 over them (its fastest branch: 385 s)."""


def footprint(indenter, depth: float | None, ramps: list) -> float | None:
    """The probe's footprint moment [m^2] (module doc) from background presses (ramp
    depths [m] and force readings [N], and the readings at the hold's start), or None when
    it cannot be had: a wedge, a force target (its depths differ from point to point), or
    presses whose hold read no force (below the sensor's resolution)."""
    if indenter.kind == "flat":
        return detection.footprint_variance_flat(indenter.size)
    usable = [r for r in ramps if r is not None and r[0].size >= 3]
    if indenter.kind != "sphere" or depth is None or not usable:
        return None
    top = min(float(r[0].max()) for r in usable)
    grid = np.linspace(0.0, top, 200)
    mean = np.mean([np.interp(grid, *_increasing(x, f)) for x, f, _ in usable], axis=0)
    ends = [e for _, _, e in usable if e.size]
    end = float(np.mean(np.concatenate(ends))) if ends else None
    if end is not None and not end > 0:
        return None
    return detection.footprint_variance_sphere(grid, mean, indenter.size, end)


def _increasing(x: np.ndarray, f: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Samples with strictly increasing ``x`` (an arm's depth can dwell for a step)."""
    keep = np.concatenate([[True], np.diff(np.maximum.accumulate(x)) > 0])
    return x[keep], f[keep]
