"""``tissuesim scan`` as an object: a raster or sliding scan of a library tissue or tissue
map, checked against the tissue's measured range, run, its map and detection summarised.

The scan itself is :mod:`tissuesim.scan` (:class:`~tissuesim.scan.raster.RasterScan`,
:class:`~tissuesim.scan.sliding.SlidingScan`); this job adds the rules the command used
to own: the defaults, the measured range, the sample and recording budgets, the local
fits, the detection and the summary.
"""

import time
from collections.abc import Callable
from dataclasses import dataclass, replace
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

MODES = ("raster", "sliding")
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
        mode: ``raster`` (ramp-hold presses) or ``sliding``.
        arm: ``psm`` or ``mocap``; indenter: an :class:`Indenter` or a kind (size
            :data:`PROBE_SIZE`).
        nodes: grid nodes per side, 1..256; cell: node spacing [m] (None: 20 mm / nodes).
        cols, rows, spacing: the raster [m].
        depth / force: the target [m] / [N], one of them (neither: 3 mm deep).
        max_depth: a force target's deepest press [m] (None: the tissue's measured depth,
            within a sphere's radius).
        rate: pressing rate [m/s]; hold: held at the target [s]; speed: sliding speed
            [m/s] (sliding only; None: 5 mm/s).
        sensor: ``thesis`` (2.5 mN resolution) or ``off`` (ideal); seed: its noise's.
        fit: also fit this model to every point's press (None: no local parameters).
        threshold: detection significance.
        frames_every: keep the node depths every this many samples (0: never).
    """

    tissue: Tissue | Entry | str | TissueMap = DEFAULT_TISSUE
    mode: str = "raster"
    arm: str = "psm"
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

    def __post_init__(self) -> None:
        object.__setattr__(self, "tissue", Tissue.of(self.tissue))
        if isinstance(self.indenter, str):
            object.__setattr__(self, "indenter", Indenter(self.indenter, PROBE_SIZE[self.indenter]))
        if self.mode not in MODES:
            raise OptionError(f"unknown scan mode {self.mode!r} (known: {', '.join(MODES)})")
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
        if self.fit is not None:
            from tissuesim.rheology import model_class

            model_class(self.fit)  # an unknown model fails now, not after the scan
        self.scan  # noqa: B018  (the raster, the target and the probe checked now)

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
        """[m] the deepest press: the depth target, or a force target's limit."""
        return self.limit_depth if self.force is not None else self.target_depth

    @property
    def least_duration(self) -> float:
        """[s] a lower bound on the scan's length, known before it is planned: every
        raster point's hold, or every row's slide."""
        if self.mode == "raster":
            return self.cols * self.rows * self.hold
        return self.rows * (self.cols - 1) * self.spacing / self.scan.speed

    @cached_property
    def scan(self):
        """The :class:`~tissuesim.scan.raster.RasterScan` or
        :class:`~tissuesim.scan.sliding.SlidingScan` the job runs."""
        from tissuesim.scan import IDEAL_SENSOR, THESIS_SENSOR, RasterScan, SlidingScan
        from tissuesim.scene import SceneSpec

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
            sensor=THESIS_SENSOR if self.sensor == "thesis" else IDEAL_SENSOR,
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
            "ramp-hold", deepest, self.rate, self.hold if self.mode == "raster" else None
        )
        warnings = [
            check_range("scan", e, proto, deepest, force, self.grid.thickness)
            for e in self.tissue.entries or (None,)
        ]
        from tissuesim.scene import world_timestep

        hint = "use fewer points or a shorter hold"
        check_samples(self.least_duration, world_timestep(), 0, hint)  # before any allocation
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
        """The scan in words, e.g. ``raster 9x9, 1.5 mm``."""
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
    ) -> "ScanningResult":
        """:meth:`check` (``force`` as there), scan, map, detect; see
        :meth:`tissuesim.session.Session.run` for ``progress`` and ``stream``."""
        self.check(force)
        start = time.perf_counter()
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
        where = {"csv": None, "trace": None, "plot": None, "rerun": "off", **(outputs or {})}
        return json_ready(
            {
                "mode": job.mode,
                "arm": job.arm,
                "indenter": {"kind": job.indenter.kind, "size_m": job.indenter.size},
                "tissue": job.tissue.describe() or job.tissue.name,
                "sources": {e.name: e.source for e in job.tissue.entries},
                "raster": {"cols": job.cols, "rows": job.rows, "spacing_m": job.spacing},
                "target": {
                    "depth_m": scan.depth,
                    "force_N": scan.force,
                    "max_depth_m": scan.max_depth,
                    "rate_m_s": scan.rate,
                },
                "sensor": {
                    "model": job.sensor,
                    "resolution_N": scan.sensor.resolution,
                    "noise_N": scan.sensor.noise,
                    "seed": job.seed,
                },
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
                "presses": int(m.n) if job.mode == "raster" else 0,  # a sliding scan: none
                "simulated_s": float(rec.t[-1]),
                "wall_time_s": self.wall_time_s,
                "real_time_factor": rec.real_time_factor,
                "csv": where["csv"],
                "trace": where["trace"],
                "plot": where["plot"],
                "rerun": where["rerun"],
            }
        )
