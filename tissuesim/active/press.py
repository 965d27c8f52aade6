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
nodes of the 20 x 20 mm patch, with the kinematic indenter.
"""

import math
from dataclasses import dataclass, field

import numpy as np

from tissuesim.drivers.phases import ScanPhase
from tissuesim.errors import ProtocolError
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
    """

    grid: int = 32
    sphere: float = 3e-3
    depth: float = 3e-3
    rate: float = 0.05
    hold: float = 0.1
    half_width: float = 6e-3
    sensor: ForceSensorModel = field(default_factory=lambda: THESIS_SENSOR)

    def __post_init__(self) -> None:
        if self.grid < 4:
            raise ProtocolError(f"the grid needs at least 4 x 4 nodes, got {self.grid}")
        for name in ("sphere", "depth", "rate", "hold", "half_width"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ProtocolError(f"{name} must be > 0, got {v}")
        if self.half_width > 10e-3:
            raise ProtocolError("the scan area must lie within the 20 x 20 mm patch")

    def scene(self) -> SceneSpec:
        return SceneSpec(
            arm="mocap",
            indenter=Indenter("sphere", self.sphere),
            grid=GridSpec(nx=self.grid, ny=self.grid, cell=PATCH_SIDE / self.grid),
        )

    def travel_speed(self) -> float:
        """[m/s] the kinematic indenter's travel speed (the scan's default)."""
        return TRAVEL["mocap"][0]


@dataclass(frozen=True)
class Press:
    """One press's observation: where [m] (relative to the patch centre), the stiffness
    and its standard error [N/m], and the simulated time of the press itself [s]."""

    x: float
    y: float
    stiffness: float
    stiffness_se: float
    duration: float


class Presser:
    """Presses on one tissue map, each with its own sensor-noise seed drawn from ``rng``."""

    def __init__(self, tissue: TissueMap, setup: PressSetup, rng: np.random.Generator):
        self.tissue, self.setup, self.rng = tissue, setup, rng
        self.scene = setup.scene()
        self.network = tissue.network(self.scene.grid)  # once, not per press

    def press(self, x: float, y: float) -> Press:
        """Press at (``x``, ``y``) [m] from the patch centre."""
        s = self.setup
        if not (abs(x) <= s.half_width + 1e-12 and abs(y) <= s.half_width + 1e-12):
            raise ProtocolError(
                f"press at ({x * 1e3:.3g}, {y * 1e3:.3g}) mm outside the +-"
                f"{s.half_width * 1e3:g} mm scan area"
            )
        job = RasterScan(
            self.scene,
            self.network,
            cols=1,
            rows=1,
            depth=s.depth,
            rate=s.rate,
            hold=s.hold,
            offset=(float(x), float(y)),
            sensor=s.sensor,
            seed=int(self.rng.integers(2**31)),
            travel_speed=SIMULATED_TRAVEL,
        )
        result = run_raster(job)
        rec = result.recording
        phase = rec["scan_phase"]
        pressing = (phase >= ScanPhase.PRESS) & (phase <= ScanPhase.RETRACT)
        duration = float(pressing.sum() * rec.timestep)
        m = result.map
        return Press(float(x), float(y), float(m.stiffness[0]), float(m.noise[0]), duration)


def travel_time(a: tuple[float, float], b: tuple[float, float], speed: float) -> float:
    """[s] a minimum-jerk move from ``a`` to ``b`` [m] peaking at ``speed`` [m/s] (the
    raster driver's: 1.875 x distance / speed)."""
    return 1.875 * math.dist(a, b) / speed
