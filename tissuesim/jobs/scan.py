"""``tissuesim scan`` as an object: a raster, sliding or active scan of a library tissue or
tissue map, checked against the tissue's measured range, run, its map and detection
summarised.

The scan itself is :mod:`tissuesim.scan` (:class:`~tissuesim.scan.raster.RasterScan`,
:class:`~tissuesim.scan.sliding.SlidingScan`) or, for the active mode, a palpation
strategy's presses (:func:`tissuesim.active.palpate.palpate`,
docs/palpation-benchmark.md); this job adds the rules the command used to own: the
defaults, the measured range, the sample and recording budgets, the local fits, the
detection and the summary.
"""

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, fields, replace
from functools import cached_property

import numpy as np

from tissuesim import detection
from tissuesim.errors import OptionError, ParameterError, ValidityError
from tissuesim.indenters import Indenter
from tissuesim.jobs.protocol import Protocol, check_samples
from tissuesim.jobs.tissue import DEFAULT_TISSUE, Tissue
from tissuesim.jobs.validity import check_range
from tissuesim.library import Entry
from tissuesim.tissue import PATCH_SIDE
from tissuesim.tissue.grid import GridSpec
from tissuesim.tissue.maps import TissueMap

MODES = ("raster", "sliding", "active")
DEFAULT_STRATEGY = "gp-levelset"
"""The active scan's strategy. In the benchmark (docs/palpation-benchmark.md, sections
5.5-5.7) it comes within 0.01 mm and 0.013 IoU of the 81-press raster on the columns
(localisation 0.06 mm against 0.05, IoU 0.908 against 0.921; single inclusions >= 3x,
3 seeds) and equals it on the layer (0.974, one seed), with no false inclusion in 40 runs
on the phantoms without one. ``gp-levelset-stop`` uses fewer presses (25.1) but stopped
too early on two layer phantoms."""

NOT_ACTIVE = {
    "cols": "--points",
    "rows": "--points",
    "spacing": "--spacing",
    "speed": "--speed",
    "fit": "--fit",
    "threshold": "--threshold",
}
"""Fields (and their options) an active scan does not read: its strategy chooses the
points, its estimator detects; refused when they differ from their defaults."""
ACTIVE_ONLY = {"strategy": "--strategy", "budget": "--budget"}
"""Fields (and their options) only an active scan reads; the other modes refuse them."""
SENSORS = ("thesis", "off")
PROBE_SIZE = {"sphere": 3e-3, "flat": 2e-3, "wedge": 30e-3}
"""Default probe sizes [m]: sphere radius, flat face side, wedge edge (the default scan,
the one docs/inclusions.md and tests/test_detection.py measure)."""

MAX_SURFACE_VALUES = 30_000_000
"""Largest number of node depths [frames x nodes] a recording keeps (as ``palpate``)."""


@dataclass(frozen=True)
class ScanningJob:
    """One scan, as ``tissuesim scan`` runs it (SI).

    Attributes:
        tissue: a library entry or its name, a tissue map, or a :class:`Tissue`.
        mode: ``raster`` (ramp-hold presses), ``sliding`` or ``active`` (a strategy's
            presses, each on rested tissue in a session of its own: :meth:`press_setup`).
        arm: ``psm`` or ``mocap`` (None: ``psm``; an active scan: ``mocap``, the only
            one it takes); indenter: an :class:`Indenter` or a kind (size
            :data:`PROBE_SIZE`; an active scan: a sphere of at least the depth presses'
            3 mm).
        nodes: grid nodes per side, 1..256 (active: 4..256); cell: node spacing [m]
            (None: 20 mm / nodes, the only one an active scan takes).
        cols, rows, spacing: the raster [m] (not an active scan's).
        depth / force: the target [m] / [N], one of them (neither: 3 mm deep).
        max_depth: a force target's deepest press [m] (None: the tissue's measured depth,
            within a sphere's radius).
        rate: pressing rate [m/s]; hold: held at the target [s]; speed: sliding speed
            [m/s] (sliding only; None: 5 mm/s).
        sensor: ``thesis`` (2.5 mN resolution) or ``off`` (ideal); seed: its noise's
            (an active scan: its generators', :func:`tissuesim.active.palpate.generators`).
        fit: also fit this model to every point's press (None: no local parameters).
        threshold: detection significance.
        frames_every: keep the node depths every this many samples (0: never; an active
            scan keeps no recording).
        strategy: an active scan's strategy, a key of
            :data:`tissuesim.active.strategies.STRATEGIES` (None: :data:`DEFAULT_STRATEGY`).
        budget: an active scan's most map presses (None: the strategy's own, 30; raster 81).

    An active scan refuses the raster's and sliding scan's options (:data:`NOT_ACTIVE`)
    when they differ from their defaults, a force target, another arm or probe, and a
    recording; the other modes refuse :data:`ACTIVE_ONLY`.
    """

    tissue: Tissue | Entry | str | TissueMap = DEFAULT_TISSUE
    mode: str = "raster"
    arm: str | None = None
    indenter: Indenter | str = "sphere"
    nodes: int = 32
    cell: float | None = None
    cols: int = 9
    rows: int = 9
    spacing: float = 1.5e-3
    depth: float | None = None
    force: float | None = None
    max_depth: float | None = None
    rate: float = 750e-3 / 60
    hold: float = 0.2
    speed: float | None = None
    sensor: str = "thesis"
    seed: int = 0
    fit: str | None = None
    threshold: float = detection.THRESHOLD
    frames_every: int = 0
    strategy: str | None = None
    budget: int | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "tissue", Tissue.of(self.tissue))
        if isinstance(self.indenter, str):
            object.__setattr__(self, "indenter", Indenter(self.indenter, PROBE_SIZE[self.indenter]))
        if self.mode not in MODES:
            raise OptionError(f"unknown scan mode {self.mode!r} (known: {', '.join(MODES)})")
        if self.arm is None:
            object.__setattr__(self, "arm", "mocap" if self.mode == "active" else "psm")
        if self.sensor not in SENSORS:
            raise OptionError(f"unknown sensor {self.sensor!r} (known: {', '.join(SENSORS)})")
        if not 1 <= self.nodes <= 256:
            raise ParameterError("grid", f"must be 1..256 nodes a side, got {self.nodes}")
        if self.force is not None and self.depth is not None:
            raise OptionError("give either --depth or --target-force, not both")
        if self.max_depth is not None and self.force is None:
            raise OptionError("--max-depth applies to a --target-force scan only")
        if self.mode == "raster" and self.speed is not None:
            raise OptionError("--speed applies to a sliding scan only")
        if not self.hold >= 0:
            raise OptionError(f"--hold must be >= 0, got '{self.hold:g}s'")
        if self.frames_every < 0:
            raise ParameterError("frames_every", f"must be >= 0, got {self.frames_every}")
        if self.mode == "active":
            self._check_active()
            return
        if given := self._given(ACTIVE_ONLY):
            raise OptionError(f"{' and '.join(given)}: for an active scan only (--mode active)")
        if self.fit is not None:
            from tissuesim.rheology import model_class

            model_class(self.fit)  # an unknown model fails now, not after the scan
        self.scan  # noqa: B018  (the raster, the target and the probe checked now)

    def _given(self, options: dict) -> list[str]:
        """The options of ``options`` (field -> option) whose fields differ from their
        defaults, each once."""
        default = {f.name: f.default for f in fields(self)}
        return list(dict.fromkeys(o for n, o in options.items() if getattr(self, n) != default[n]))

    def _check_active(self) -> None:
        """An active scan's refusals: what its press is not (the kinematic indenter's
        sphere to a depth, on the 20 x 20 mm patch) and the options it does not read."""
        from tissuesim.active.depth import PRESS_DEPTHS
        from tissuesim.scan.raster import check_probe

        if given := self._given(NOT_ACTIVE):
            raise OptionError(
                f"{', '.join(given)}: for a raster or sliding scan; an active scan presses where "
                "its strategy chooses"
            )
        if self.arm != "mocap":
            raise OptionError(
                f"--arm {self.arm}: an active scan presses with the kinematic indenter (mocap)"
            )
        if self.indenter.kind != "sphere":
            raise OptionError(f"--indenter {self.indenter.kind}: an active scan presses a sphere")
        if self.force is not None:
            raise OptionError("--target-force: an active scan presses to a depth (--depth)")
        if self.cell is not None and not math.isclose(self.cell, PATCH_SIDE / self.nodes):
            raise OptionError(
                f"--cell: an active scan's grid spans the {PATCH_SIDE * 1e3:g} mm patch "
                "(its cell is 20 mm / --grid)"
            )
        if self.frames_every:
            raise OptionError(
                "--rerun: an active scan keeps no recording (each press runs in a session of "
                "its own); use --rerun off"
            )
        setup = self.press_setup  # the grid, rate and hold checked
        check_probe(setup.scene(), setup.depth)
        if self.indenter.size < max(PRESS_DEPTHS) * (1 - 1e-9):
            raise OptionError(
                f"--indenter-size: an active scan presses each inclusion it finds "
                f"{max(PRESS_DEPTHS) * 1e3:g} mm deep (its depth estimate), beyond a "
                f"{self.indenter.size * 1e3:g} mm sphere's radius"
            )
        self.max_presses  # noqa: B018  (the strategy and the budget checked now)

    @property
    def strategy_name(self) -> str | None:
        """An active scan's strategy (None for the other modes)."""
        if self.mode != "active":
            return None
        return self.strategy or DEFAULT_STRATEGY

    @cached_property
    def max_presses(self) -> int:
        """An active scan's budget: ``budget``, or its strategy's own."""
        from tissuesim.active.strategies import make_strategy

        hw = self.press_setup.half_width
        return make_strategy(self.strategy_name, hw, np.random.default_rng(0), self.budget).budget

    @cached_property
    def press_setup(self):
        """An active scan's :class:`~tissuesim.active.press.PressSetup`: the job's grid,
        sphere, depth, rate, hold and sensor; the scan area +-6 mm (the default raster's
        12 x 12 mm)."""
        from tissuesim.active.press import PressSetup

        return PressSetup(
            grid=self.nodes,
            sphere=self.indenter.size,
            depth=self.target_depth,
            rate=self.rate,
            hold=self.hold,
            sensor=self.sensor_model,
        )

    @property
    def sensor_model(self):
        """The :class:`~tissuesim.scan.ForceSensorModel` of ``sensor``."""
        from tissuesim.scan import IDEAL_SENSOR, THESIS_SENSOR

        return THESIS_SENSOR if self.sensor == "thesis" else IDEAL_SENSOR

    @cached_property
    def grid(self) -> GridSpec:
        cell = self.cell if self.cell is not None else PATCH_SIDE / self.nodes
        return GridSpec(self.nodes, self.nodes, cell)

    @property
    def target_depth(self) -> float | None:
        """[m] the depth target (None for a force target)."""
        if self.force is not None:
            return None
        return 3e-3 if self.depth is None else self.depth

    @property
    def limit_depth(self) -> float:
        """[m] a force target's deepest press: ``max_depth``, or the tissue's measured depth
        (the shallowest of its tissues), within a sphere's radius."""
        if self.max_depth is not None:
            return self.max_depth
        measured = min(
            (e.validity.depth_m for e in self.tissue.entries if e.validity), default=4e-3
        )
        ind = self.indenter
        return min(measured, ind.size) if ind.kind == "sphere" else measured

    @property
    def deepest(self) -> float:
        """[m] the deepest press: the depth target, or a force target's limit (an active
        scan: or its depth presses')."""
        if self.force is not None:
            return self.limit_depth
        if self.mode == "active":
            from tissuesim.active.depth import PRESS_DEPTHS

            return max(self.target_depth, *PRESS_DEPTHS)
        return self.target_depth

    @property
    def least_duration(self) -> float:
        """[s] a lower bound on the length of the scan's session, known before it is
        planned: every raster point's hold, every row's slide, or an active scan's one
        press's hold (each press has its own session)."""
        if self.mode == "raster":
            return self.cols * self.rows * self.hold
        if self.mode == "active":
            return self.hold
        return self.rows * (self.cols - 1) * self.spacing / self.scan.speed

    @cached_property
    def scan(self):
        """The :class:`~tissuesim.scan.raster.RasterScan` or
        :class:`~tissuesim.scan.sliding.SlidingScan` the job runs (an active scan:
        :meth:`press_setup`)."""
        from tissuesim.scan import RasterScan, SlidingScan
        from tissuesim.scene import SceneSpec

        if self.mode == "active":
            raise OptionError("an active scan has no raster: see ScanningJob.press_setup")
        spec = SceneSpec(arm=self.arm, indenter=self.indenter, grid=self.grid)
        kw = dict(
            scene=spec,
            tissue=self.tissue.map or self.tissue.params,
            cols=self.cols,
            rows=self.rows,
            spacing=self.spacing,
            depth=self.target_depth,
            force=self.force,
            rate=self.rate,
            hold=self.hold,
            max_depth=self.limit_depth,
            sensor=self.sensor_model,
            seed=self.seed,
        )
        if self.mode == "raster":
            return RasterScan(**kw)
        return SlidingScan(speed=5e-3 if self.speed is None else self.speed, **kw)

    @property
    def inputs(self) -> tuple[str, ...]:
        """Files the job reads (outputs must not overwrite them)."""
        return self.tissue.files

    def _prepared(self):
        from tissuesim.scan.raster import RasterRun
        from tissuesim.scan.sliding import SlidingRun

        if "prepared" not in self.__dict__:  # a session runs once: a fresh one per run
            self.__dict__["prepared"] = (RasterRun if self.mode == "raster" else SlidingRun)(
                self.scan
            )
        return self.__dict__["prepared"]

    def check(self, force: bool = False) -> list[str]:
        """Refuse what cannot or should not run; return the warnings of a forced run.

        Refused (:class:`~tissuesim.errors.ValidityError`): a press at or beyond the
        tissue's thickness; outside the range a tissue of the scan was measured over,
        unless ``force``; more than :data:`~tissuesim.jobs.protocol.MAX_SAMPLES` samples;
        more than :data:`MAX_SURFACE_VALUES` node depths kept (``frames_every``).
        """
        deepest = self.deepest
        proto = Protocol(
            "ramp-hold", deepest, self.rate, self.hold if self.mode != "sliding" else None
        )
        warnings = [
            check_range("scan", e, proto, deepest, force, self.grid.thickness)
            for e in self.tissue.entries or (None,)
        ]
        from tissuesim.scene import world_timestep

        hint = "use fewer points or a shorter hold"
        if self.mode == "active":
            hint = "use a shorter hold"
        check_samples(self.least_duration, world_timestep(), 0, hint)  # before any allocation
        if self.mode == "active":  # each press plans its own one-point raster
            return [w for w in warnings if w]
        prepared = self._prepared()
        dt = prepared.session.timestep
        check_samples(prepared.steps * dt, dt, 0, hint)
        if self.frames_every and (prepared.steps / self.frames_every + 1) * self.grid.n > (
            MAX_SURFACE_VALUES
        ):
            raise ValidityError(
                f"the recording would keep more than {MAX_SURFACE_VALUES:.3g} node depths: use "
                "--rerun off or a coarser grid"
            )
        return [w for w in warnings if w]

    def describe(self) -> str:
        """The scan in words, e.g. ``raster 9x9, 1.5 mm`` or ``active gp-levelset-stop, at
        most 30 presses``."""
        if self.mode == "active":
            return f"active {self.strategy_name}, at most {self.max_presses} presses"
        return f"{self.mode} {self.cols}x{self.rows}, {self.spacing * 1e3:g} mm"

    def metadata(self) -> dict:
        """What the rerun recording's metadata shows."""
        ind, g = self.indenter, self.grid
        d, f = self.target_depth, self.force
        return {
            "scan": self.describe(),
            "arm": self.arm,
            "indenter": f"{ind.kind} {ind.size * 1e3:g} mm",
            "tissue": self.tissue.describe() or self.tissue.name,
            "target": f"depth {d * 1e3:g} mm" if d else f"force {f * 1e3:g} mN",
            "sensor": self.sensor,
            "grid": f"{g.nx} x {g.ny} nodes, cell {g.cell * 1e3:g} mm",
        }

    def run(
        self,
        progress: Callable[[float], None] | None = None,
        stream: Callable | None = None,
        force: bool = False,
    ) -> "ScanningResult | ActiveScanResult":
        """:meth:`check` (``force`` as there), scan, map, detect; see
        :meth:`tissuesim.session.Session.run` for ``progress`` and ``stream`` (an active
        scan reports no progress and streams nothing: its presses are sessions of their
        own, each checking for a stop signal)."""
        self.check(force)
        start = time.perf_counter()
        if self.mode == "active":
            from tissuesim.active.palpate import generators, palpate

            tissue = self.tissue.map or TissueMap.uniform(self.tissue.params, self.tissue.name)
            run = palpate(
                tissue, self.strategy_name, generators(self.seed), self.press_setup, self.budget
            )
            return ActiveScanResult(self, run, time.perf_counter() - start)
        result = self.__dict__.pop("prepared").run(
            progress, stream=stream, frames_every=self.frames_every
        )
        m = result.map
        if self.fit is not None:
            m = replace(m, params=detection.local_parameters(result.curves, self.fit, self.seed))
        det = detection.detect(m, threshold=self.threshold)
        truth = detection.compare(det, m, self.tissue.map, self.grid) if self.tissue.map else None
        return ScanningResult(self, result, m, det, truth, time.perf_counter() - start)


@dataclass(eq=False)
class ScanningResult:
    """A scan's outcome.

    Attributes:
        job: the job; scan: the :class:`~tissuesim.scan.raster.ScanResult` (recording,
            curves); map: the stiffness map (with local parameters after a fit);
        detection: the inclusion found (or not); truth: errors against the tissue map
            (None without one); wall_time_s: the scan's wall time [s].
    """

    job: ScanningJob
    scan: object
    map: detection.StiffnessMap
    detection: detection.Detection
    truth: dict | None
    wall_time_s: float

    @property
    def recording(self):
        return self.scan.recording

    def metadata(self) -> dict:
        """What the rerun recording's metadata shows (:meth:`ScanningJob.metadata`)."""
        return self.job.metadata()

    def table(self) -> dict:
        """The stiffness map's CSV columns (:func:`tissuesim.detection.map_table`)."""
        return detection.map_table(self.map, self.detection, self.job.tissue.map, self.job.grid)

    def summary(self, outputs: dict | None = None) -> dict:
        """Exactly what ``tissuesim scan --json`` prints, JSON-ready (SI; ``outputs``: the
        ``csv``, ``trace``, ``plot`` and ``rerun`` it wrote, None or ``off`` by default)."""
        from tissuesim.outputs import json_ready

        job, scan, m, rec = self.job, self.job.scan, self.map, self.recording
        valid = np.isfinite(m.stiffness)
        return json_ready(
            {
                **_scanned(job),
                "raster": {"cols": job.cols, "rows": job.rows, "spacing_m": job.spacing},
                "target": {
                    "depth_m": scan.depth,
                    "force_N": scan.force,
                    "max_depth_m": scan.max_depth,
                    "rate_m_s": scan.rate,
                },
                "sensor": _sensor(job),
                "map": {
                    "points": int(m.n),
                    "valid_points": int(valid.sum()),
                    "median_stiffness_N_per_m": float(np.median(m.stiffness[valid])),
                    "median_relative_se": float(np.median(m.noise[valid] / m.stiffness[valid])),
                    "footprint_variance_m2": m.footprint_var,
                    "local_parameters": sorted(m.params),
                },
                "detection": self.detection.summary(),
                "ground_truth": self.truth,
                "force_target_hit_max_depth": int(np.sum(self.scan.reached_max)),
                "samples": int(rec.t.size),
                # indentations: a raster's points; a sliding scan presses once and shifts
                # between its rows in contact (its map's samples: map.points)
                "presses": int(m.n) if job.mode == "raster" else 1,
                "simulated_s": float(rec.t[-1]),
                "wall_time_s": self.wall_time_s,
                "real_time_factor": rec.real_time_factor,
                **_written(outputs),
            }
        )


@dataclass(eq=False)
class ActiveScanResult:
    """An active scan's outcome.

    Attributes:
        job: the job; palpation: the :class:`~tissuesim.active.palpate.ActivePalpation`
            (its presses, map estimate, fitted outlines and depths); wall_time_s: the
            scan's wall time [s].
    """

    job: ScanningJob
    palpation: object
    wall_time_s: float

    def metadata(self) -> dict:
        """What a recording's metadata would show (:meth:`ScanningJob.metadata`)."""
        return self.job.metadata()

    @property
    def presses(self) -> list:
        """Every press in order: the map's, then each fitted inclusion's depth presses."""
        run = self.palpation
        return [*run.presses, *(p for ps in run.depth_presses for p in ps)]

    def table(self) -> dict:
        """The CSV columns, one row per press (:attr:`presses`): where, its depth [m], its
        stiffness and standard error [N/m], its own press-hold-retract time [s], and
        ``kind``: ``map`` (the strategy's) or ``depth`` (at a fitted inclusion's centre)."""
        presses, n_map = self.presses, len(self.palpation.presses)
        depth = self.job.press_setup.depth

        def column(get) -> np.ndarray:
            return np.array([get(p) for p in presses], dtype=float)

        return {
            "x_m": column(lambda p: p.x),
            "y_m": column(lambda p: p.y),
            "depth_m": column(lambda p: depth if p.depth is None else p.depth),
            "stiffness_N_per_m": column(lambda p: p.stiffness),
            "stiffness_se_N_per_m": column(lambda p: p.stiffness_se),
            "duration_s": column(lambda p: p.duration),
            "kind": np.array(["map"] * n_map + ["depth"] * (len(presses) - n_map)),
        }

    @property
    def shapes(self) -> list:
        """The fitted inclusions' shapes (:class:`~tissuesim.tissue.regions.Ellipse`)."""
        est = self.palpation.estimate
        return est.fitted.shapes if est is not None and est.fitted is not None else []

    @property
    def truth(self) -> list[dict] | None:
        """Per region of the tissue map stiffer than its base
        (:meth:`~tissuesim.tissue.maps.TissueMap.inclusions`): its centre [m] and area
        [m^2], and the fitted inclusion nearest to it: the distance between the centres
        [m] and its area error (a fraction of the region's); None without such a region."""
        truth, patch = self.job.tissue.map, self.job.grid.size
        regions = truth.inclusions(patch) if truth is not None else []
        if not regions:
            return None
        fitted = [s.geometry(patch) for s in self.shapes]
        out = []
        for r in regions:
            row = {
                "region": r["name"],
                "true_centre_m": [float(v) for v in r["centre_m"]],
                "true_area_m2": float(r["area_m2"]),
                "localisation_error_m": None,
                "area_error_fraction": None,
            }
            if fitted:
                centre, area = min(fitted, key=lambda g: math.dist(g[0], r["centre_m"]))
                row["localisation_error_m"] = math.dist(centre, r["centre_m"])
                row["area_error_fraction"] = float(area / r["area_m2"] - 1.0)
            out.append(row)
        return out

    def summary(self, outputs: dict | None = None) -> dict:
        """Exactly what ``tissuesim scan --mode active --json`` prints, JSON-ready (SI):
        the press, the strategy, :meth:`ActivePalpation.summary
        <tissuesim.active.palpate.ActivePalpation.summary>` (presses, depth presses,
        simulated time, travel, found, per fitted inclusion its centre, semi-axes, angle,
        contrast and depth with its uncertainty), :attr:`truth` and the outputs
        (``outputs`` as :meth:`ScanningResult.summary`)."""
        from tissuesim.active.depth import PRESS_DEPTHS
        from tissuesim.outputs import json_ready

        job, setup = self.job, self.job.press_setup
        return json_ready(
            {
                **_scanned(job),
                "strategy": job.strategy_name,
                "budget": job.max_presses,
                "scan_area_half_width_m": setup.half_width,
                "target": {
                    "depth_m": setup.depth,
                    "rate_m_s": setup.rate,
                    "hold_s": setup.hold,
                    "depth_presses_m": list(PRESS_DEPTHS),
                },
                "sensor": _sensor(job),
                "grid": {"nodes": setup.grid, "cell_m": PATCH_SIDE / setup.grid},
                **self.palpation.summary(),
                "ground_truth": self.truth,
                "wall_time_s": self.wall_time_s,
                **_written(outputs),
            }
        )


def _scanned(job: ScanningJob) -> dict:
    """Every scan summary's first keys: the mode, the probe and the tissue."""
    return {
        "mode": job.mode,
        "arm": job.arm,
        "indenter": {"kind": job.indenter.kind, "size_m": job.indenter.size},
        "tissue": job.tissue.describe() or job.tissue.name,
        "sources": {e.name: e.source for e in job.tissue.entries},
    }


def _sensor(job: ScanningJob) -> dict:
    sensor = job.sensor_model
    return {
        "model": job.sensor,
        "resolution_N": sensor.resolution,
        "noise_N": sensor.noise,
        "seed": job.seed,
    }


def _written(outputs: dict | None) -> dict:
    """The outputs a run wrote (``csv``, ``trace``, ``plot``: None by default; ``rerun``:
    ``off``)."""
    where = {"csv": None, "trace": None, "plot": None, "rerun": "off", **(outputs or {})}
    return {k: where[k] for k in ("csv", "trace", "plot", "rerun")}
