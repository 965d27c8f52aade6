"""One press: an indentation at a point to a fixed depth, and the stiffness it measures.

A press is a one-point raster (:class:`tissuesim.scan.RasterScan`, the scan's press
machinery: travel lifted, ramp to the depth, hold, retract) read through the thesis's
force sensor (:data:`tissuesim.scan.THESIS_SENSOR`, 2.5 mN resolution, thesis chapter
6), its observation the secant stiffness mean force / mean depth over the hold [N/m].
Each press runs in its own session on rested tissue: the liver's slowest relaxation
(385 s) would carry over between the presses of a real scan; here no press remembers
the one before (a stated simplification, the same for every strategy).

The fast press (:class:`PressSetup` defaults) is the benchmark's: a 3 mm sphere pressed
3 mm (the scan's default) at 50 mm/s (four times the liver's fastest measured rate, 750
mm/min, Table 4.4: outside the measured range, chosen for speed), held 0.1 s, on 32 x 32
nodes of the 20 x 20 mm patch, with the kinematic indenter. On the layer
(``coupling="layer"``, :meth:`PressSetup.benchmark`) the sphere is 8 mm, the depth 0.4
mm and the grid 64 x 64: the layer's local strain under a sphere grows as
``sqrt(d / R)``, and the columns' press drives the liver's exponential law far beyond
the strain it was measured to (:data:`LAYER_DEPTH`).
"""

import math
from dataclasses import dataclass, field

import numpy as np

from tissuesim.drivers.phases import ScanPhase
from tissuesim.errors import ProtocolError, ValidityError
from tissuesim.indenters import Indenter
from tissuesim.scan import THESIS_SENSOR, ForceSensorModel, RasterScan, run_raster
from tissuesim.scan.raster import TRAVEL
from tissuesim.scene import SceneSpec
from tissuesim.tissue.grid import GridSpec
from tissuesim.tissue.maps import TissueMap

PATCH_SIDE = 20e-3
"""[m] the patch's side, whatever the grid (the scan's default patch)."""

SIMULATED_TRAVEL = 1.0
"""[m/s] the lifted move to the press point inside a press's own session: the kinematic
indenter has no dynamics to excite and the move touches nothing, so it is made fast; the
benchmark books the travel at the scan's speed instead (:func:`travel_time`)."""

COUPLINGS = ("columns", "layer")
"""The tissue mechanics a press runs on (:data:`tissuesim.tissue.grid.COUPLINGS` but the
membrane, whose tension no tissue of the library specifies)."""

LAYER_DEPTH = 0.4e-3
"""[m] the layer's press depth, 0.05 of :data:`LAYER_SPHERE`: the layer's local strain
under a sphere peaks near ``0.85 sqrt(d / R)`` (Hertz's pressure over the modulus,
whatever ``R``), 0.19 here (0.197-0.199 on the grid), within the 0.2 (4 mm on the 20 mm
specimens) the liver's law was measured to. The columns' 3 mm sphere 3 mm deep reaches
0.96 on the layer, where the exponential law gives 26 kN (the sensor saturates at 40
N; the same layer with linear springs: 2.2 mN)."""

LAYER_SPHERE = 8e-3
"""[m] the layer's press sphere: at a fixed strain the force grows as ``R^2``, and 8 mm
makes the healthy liver read 7.3 mN, so that the thesis's sensor's 0.25 mN over the hold
is 3.4 % of it (the columns' press: 4.9 %; a 6 mm sphere: 6.4 %)."""

LAYER_GRID = 64
"""Nodes per side of the layer's press: its contact (radius ``sqrt(R d)`` = 1.8 mm) is
5.7 cells in radius, and its healthy reading varies over sub-cell positions by 0.18 % (sd;
32 x 32: 1.0 %), below the map's 0.5 % ripple (:data:`tissuesim.detection.SIGMA_FLOOR`)."""


@dataclass(frozen=True)
class PressSetup:
    """How every press is made (SI).

    Attributes:
        grid: nodes per side of the 20 x 20 mm patch (:data:`PATCH_SIDE`).
        sphere: the spherical indenter's radius [m].
        depth: press depth [m]; rate: ramp rate [m/s]; hold: hold time [s].
        half_width: presses are allowed within +-half_width of the patch centre [m]
            (the scan area: the default raster's 12 x 12 mm).
        sensor: the force sensor.
        coupling: the tissue's mechanics, one of :data:`COUPLINGS`: ``columns`` (the
            thesis's independent surface elements) or ``layer`` (a layer of the tissue's
            material, laterally coupled; :meth:`benchmark` gives its press).
    """

    grid: int = 32
    sphere: float = 3e-3
    depth: float = 3e-3
    rate: float = 0.05
    hold: float = 0.1
    half_width: float = 6e-3
    sensor: ForceSensorModel = field(default_factory=lambda: THESIS_SENSOR)
    coupling: str = "columns"

    def __post_init__(self) -> None:
        if self.grid < 4:
            raise ProtocolError(f"the grid needs at least 4 x 4 nodes, got {self.grid}")
        for name in ("sphere", "depth", "rate", "hold", "half_width"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ProtocolError(f"{name} must be > 0, got {v}")
        if self.half_width > 10e-3:
            raise ProtocolError("the scan area must lie within the 20 x 20 mm patch")
        if self.coupling not in COUPLINGS:
            raise ProtocolError(
                f"unknown coupling {self.coupling!r} for a press (known: {', '.join(COUPLINGS)})"
            )

    @classmethod
    def benchmark(cls, coupling: str = "columns") -> "PressSetup":
        """The benchmark's press on ``coupling``'s tissue: the defaults on the columns; on
        the layer :data:`LAYER_GRID`, :data:`LAYER_SPHERE` and :data:`LAYER_DEPTH`."""
        if coupling == "layer":
            return cls(LAYER_GRID, LAYER_SPHERE, LAYER_DEPTH, coupling=coupling)
        return cls(coupling=coupling)

    def scene(self) -> SceneSpec:
        return SceneSpec(
            arm="mocap",
            indenter=Indenter("sphere", self.sphere),
            grid=GridSpec(
                nx=self.grid, ny=self.grid, cell=PATCH_SIDE / self.grid, coupling=self.coupling
            ),
        )

    def travel_speed(self) -> float:
        """[m/s] the kinematic indenter's travel speed (the scan's default)."""
        return TRAVEL["mocap"][0]


@dataclass(frozen=True)
class Press:
    """One press's observation: where [m] (relative to the patch centre), the stiffness
    and its standard error [N/m], the simulated time of the press itself [s], and its
    depth [m] (None: the setup's), and its force curve (a :class:`tissuesim.curves.Curve`:
    time from the press's start [s], probe depth [m], force reading [N]; None in a log)."""

    x: float
    y: float
    stiffness: float
    stiffness_se: float
    duration: float
    depth: float | None = None
    curve: object = field(default=None, repr=False, compare=False)


class Presser:
    """Presses on one tissue map, each with its own sensor-noise seed drawn from ``rng``."""

    def __init__(self, tissue: TissueMap, setup: PressSetup, rng: np.random.Generator):
        self.tissue, self.setup, self.rng = tissue, setup, rng
        self.scene = setup.scene()
        self.network = tissue.network(self.scene.grid)  # once, not per press

    def job(self, x: float, y: float, depth: float | None = None) -> RasterScan:
        """The press of :meth:`press` as a one-point raster, its sensor's seed drawn."""
        s = self.setup
        depth = s.depth if depth is None else float(depth)
        if not (math.isfinite(depth) and 0 < depth <= s.sphere):
            raise ProtocolError(
                f"press depth {depth * 1e3:.3g} mm: must be > 0 and at most the sphere's "
                f"{s.sphere * 1e3:g} mm radius"
            )
        if not (abs(x) <= s.half_width + 1e-12 and abs(y) <= s.half_width + 1e-12):
            raise ProtocolError(
                f"press at ({x * 1e3:.3g}, {y * 1e3:.3g}) mm outside the +-"
                f"{s.half_width * 1e3:g} mm scan area"
            )
        return RasterScan(
            self.scene,
            self.network,
            cols=1,
            rows=1,
            depth=depth,
            rate=s.rate,
            hold=s.hold,
            offset=(float(x), float(y)),
            sensor=s.sensor,
            seed=int(self.rng.integers(2**31)),
            travel_speed=SIMULATED_TRAVEL,
        )

    def press(self, x: float, y: float, depth: float | None = None) -> Press:
        """Press at (``x``, ``y``) [m] from the patch centre, to ``depth`` [m] (None: the
        setup's; the ramp keeps the setup's rate, so a shallower press is shorter).

        Raises:
            ValidityError: the sensor read its capacity: the reading is clipped, so the
                stiffness would be a lower bound only.
        """
        job = self.job(x, y, depth)
        result = run_raster(job)
        rec = result.recording
        phase = rec["scan_phase"]
        pressing = (phase >= ScanPhase.PRESS) & (phase <= ScanPhase.RETRACT)
        capacity = self.setup.sensor.capacity
        if np.any(np.abs(rec["force_measured_N"][pressing]) >= capacity):
            raise ValidityError(
                f"the press at ({x * 1e3:.3g}, {y * 1e3:.3g}) mm, {job.depth * 1e3:.3g} mm "
                f"deep, saturated the force sensor at its {capacity:g} N capacity "
                f"({self.setup.coupling}: PressSetup.benchmark gives a press within it)"
            )
        duration = float(pressing.sum() * rec.timestep)
        m = result.map
        return Press(
            float(x),
            float(y),
            float(m.stiffness[0]),
            float(m.noise[0]),
            duration,
            job.depth,
            result.curves[0],
        )


def travel_time(a: tuple[float, float], b: tuple[float, float], speed: float) -> float:
    """[s] a minimum-jerk move from ``a`` to ``b`` [m] peaking at ``speed`` [m/s] (the
    raster driver's: 1.875 x distance / speed)."""
    return 1.875 * math.dist(a, b) / speed
