"""The forward model of a press: what secant stiffness a press reads over a stiffness field.

On the surface-element tissue (one element under every node, no lateral coupling) the
press's hold force is the sum of its nodes' forces. A node at distance ``r`` from the
sphere's axis is the base element pressed from rest at the press rate to its own depth
``u(r) = d - (R - sqrt(R^2 - r^2))`` (it is touched later, the further out it is, and its
ramp ends with the sphere's), then held; a ``stiffness_scale`` ``s`` inclusion scales its
force exactly (docs/tissue-maps.md). So the press reads

    S(p) / S_bg(p) = sum_q s(q) g(|p - q|) / sum_q g(|p - q|),   g(r) = F_hold(u(r)),

``F_hold(u)`` the base element's mean force over the hold [N/m^2] (the same average the
press takes), on a fine quadrature of the footprint, and ``S_bg`` the healthy reading.
Exact in the continuum for a surface inclusion of a scaled base; for a buried one the
series mixing changes the exponents a little (the fitted contrast is then effective);
the 32 x 32 grid's own ripple is 0.5 % (:data:`tissuesim.detection.SIGMA_FLOOR`).

The blur is wide: the 3 mm sphere pressed 3 mm touches a disc of 3 mm radius, as large
as the benchmark's inclusions. The map's half maximum is therefore not the boundary: at
the edge of a disc of radius ``a`` the press reads :meth:`Footprint.edge_fraction` of
the contrast at its centre, 0.5 only for a half plane (docs/palpation-benchmark.md).

On the layer (``setup.coupling == "layer"``) the nodes are coupled, and ``g`` is the
healthy press's own contact pressure: each node's mean force over the hold in simulated
presses on the uniform healthy tissue (:meth:`Footprint.simulated`). It is exact there
for a surface inclusion of a scaled base too, up to its sampling of sub-cell positions:
the layer's operator is the homogeneous tissue's (docs/layer.md), so the nodes'
equivalent depths do not depend on their laws, and a node ``s`` times stiffer presses
with ``s`` times the force. Against the layer's presses on the phantoms' discs it is
within 0.17 % of the excess on 64 x 64 nodes (3.6 % on 32 x 32: a sub-cell sampling
error; tests/test_active_layer.py). That the operator does not gather load onto a stiff
inclusion is the simulator's approximation (17.7 % of the peak force below a finite-
element reference, docs/layer.md), not the footprint's.
"""

import dataclasses
import functools
import itertools
import math
from dataclasses import dataclass

import numpy as np

from tissuesim.active.press import Presser, PressSetup
from tissuesim.drivers.phases import ScanPhase
from tissuesim.rheology.base import ModelParams
from tissuesim.scan.raster import RasterRun
from tissuesim.scan.sensor import IDEAL_SENSOR
from tissuesim.sensors import Sensor
from tissuesim.simulate import simulate_batch
from tissuesim.tissue.maps import TissueMap
from tissuesim.tissue.regions import Disc

QUADRATURE = 0.2e-3
"""[m] spacing of the footprint's quadrature points (a third of a 32 x 32 grid's cell)."""

DT = 2e-4
"""[s] time step of the element simulation behind :func:`hold_force` (300 steps of the
60 ms ramp)."""

SUBCELL = 4
"""Press positions per cell side behind :meth:`Footprint.simulated` (4 x 4): the
nodes' offsets from the press then sample the footprint every quarter cell (0.08 mm on
the layer's 64 x 64 grid; the columns' quadrature: 0.2 mm)."""


def hold_force(base: ModelParams, setup: PressSetup, u: np.ndarray) -> np.ndarray:
    """[N/m^2] the base element's mean force over the hold, pressed from rest at
    ``setup.rate`` to each depth ``u`` [m] so that its ramp ends with the sphere's (at
    ``setup.depth / setup.rate``), then held ``setup.hold``."""
    u = np.asarray(u, dtype=float)
    ramp = setup.depth / setup.rate
    t = np.arange(0.0, ramp + setup.hold + DT / 2, DT)
    # each element touched at ramp - u / rate, then following the sphere down
    x = np.clip(setup.rate * (t[:, None] - ramp) + u[None, :], 0.0, u[None, :])
    f = simulate_batch(base.network().tile(u.size), t, x)
    return f[t >= ramp - 1e-12].mean(axis=0)


def contact_disc(sphere: float, depth: float) -> tuple[np.ndarray, np.ndarray]:
    """The contact disc of a sphere of radius ``sphere`` [m] pressed ``depth`` [m] on
    :data:`QUADRATURE`: its points' offsets from the axis [m] ``(m, 2)``, and the probe's
    depth at which each is touched, ``R - sqrt(R^2 - r^2)`` [m] ``(m,)``."""
    R, d = sphere, depth
    rc = math.sqrt(max(2 * R * d - d * d, 0.0)) if d < R else R  # contact radius [m]
    n = int(math.ceil(rc / QUADRATURE))
    v = np.arange(-n, n + 1) * QUADRATURE
    gx, gy = np.meshgrid(v, v)
    r = np.hypot(gx, gy).ravel()
    keep = r < rc
    offsets = np.column_stack([gx.ravel()[keep], gy.ravel()[keep]])
    return offsets, R - np.sqrt(R * R - np.minimum(r[keep], R) ** 2)


class _NodeForces(Sensor):
    """Every node's pressing force [N] at each recorded step, kept aside (no column)."""

    def __init__(self):
        self.rows = []

    def read(self, session, out: np.ndarray) -> None:
        self.rows.append(session.tissue.pressing.copy())


def node_forces(base: ModelParams, setup: PressSetup, at: tuple[float, float]) -> np.ndarray:
    """[N] ``(n,)`` each node's mean force over the hold of ``setup``'s press at ``at``
    [m] from the patch centre on the uniform tissue ``base``, read by an ideal sensor."""
    ideal = dataclasses.replace(setup, sensor=IDEAL_SENSOR)
    run = RasterRun(Presser(TissueMap(base), ideal, np.random.default_rng(0)).job(*at))
    nodes = _NodeForces()
    rec = run.session.run(run.driver, sensors=[*run.session.default_sensors(run.driver), nodes])
    return np.mean(np.asarray(nodes.rows)[rec["scan_phase"] == ScanPhase.HOLD], axis=0)


@dataclass(frozen=True, eq=False)
class Footprint:
    """The press's weights: quadrature ``offsets`` [m] ``(m, 2)`` around the press point
    and their normalised ``weights`` ``(m,)`` (summing to 1)."""

    offsets: np.ndarray
    weights: np.ndarray

    @classmethod
    @functools.cache  # one per tissue and press: every run of a benchmark shares it
    def of(cls, base: ModelParams, setup: PressSetup) -> "Footprint":
        """The footprint of ``setup``'s sphere on tissue ``base`` (module doc): from the
        element law on the columns, :meth:`simulated` on the layer."""
        if setup.coupling == "layer":  # read by an ideal sensor whatever the setup's
            return cls.simulated(base, dataclasses.replace(setup, sensor=IDEAL_SENSOR))
        offsets, touch = contact_disc(setup.sphere, setup.depth)
        g = hold_force(base, setup, setup.depth - touch)
        return cls(offsets, g / g.sum())

    @classmethod
    @functools.cache
    def simulated(cls, base: ModelParams, setup: PressSetup) -> "Footprint":
        """The footprint as the simulator's presses weigh the tissue: the nodes' mean hold
        forces (:func:`node_forces`) in presses on the uniform ``base`` at
        :data:`SUBCELL` x :data:`SUBCELL` positions over one cell around the patch centre
        (none on a node), at the nodes' offsets from each press [m], each press's
        weights normalised and weighted equally. The grid, the sphere and the tissue
        are symmetric under the patch's mirrors and its diagonal, so only the positions
        with ``fx >= fy >= 0`` are simulated (3 of the 16) and the others mirrored."""
        grid = setup.scene().grid
        xy, fractions = grid.node_xy(), (np.arange(SUBCELL) + 0.5) / SUBCELL - 0.5
        simulated, offsets, weights = {}, [], []
        for fx, fy in itertools.product(fractions, repeat=2):
            a, b = sorted((abs(fx), abs(fy)), reverse=True)
            if (a, b) not in simulated:
                at = np.array([a, b]) * grid.cell
                f = node_forces(base, setup, tuple(at))
                keep = f > 0  # the nodes in contact
                simulated[a, b] = (xy[keep] - at, f[keep] / (f[keep].sum() * SUBCELL**2))
            o, w = simulated[a, b]
            o = o[:, ::-1] if abs(fy) > abs(fx) else o
            offsets.append(o * np.sign([fx, fy]))
            weights.append(w)
        return cls(np.concatenate(offsets), np.concatenate(weights))

    def quadrature(self, points: np.ndarray) -> np.ndarray:
        """[m] ``(n m, 2)`` the quadrature points of presses at ``points`` ``(n, 2)``,
        press by press (what :meth:`read` weighs)."""
        return (points[:, None, :] + self.offsets[None, :, :]).reshape(-1, 2)

    def read(self, e: np.ndarray) -> np.ndarray:
        """``S / S_bg - 1`` of each press from the excess ``s - 1`` ``e`` at its
        :meth:`quadrature` points."""
        return np.asarray(e).reshape(-1, self.weights.size) @ self.weights

    def contrast(self, points: np.ndarray, excess) -> np.ndarray:
        """``S / S_bg - 1`` read by presses at ``points`` [m] ``(n, 2)`` over the
        tissue's excess stiffness ``excess(xy) -> s - 1`` at points ``(k, 2)``."""
        return self.read(excess(self.quadrature(points)))

    def second_moment(self) -> float:
        """[m^2] per-axis second moment (cf. tissuesim.detection.footprint_variance_sphere)."""
        return float(self.weights @ self.offsets[:, 0] ** 2)

    def edge_fraction(self, radius: float) -> float:
        """The contrast read at the edge of a sharp disc of ``radius`` [m] over the contrast
        read at its centre: the level, as a fraction of the peak, that the disc's boundary
        sits at in a map of the presses."""

        # the boundary shared over one quadrature spacing, so that a straight edge reads 1/2
        disc = Disc(stiffness_scale=2.0, radius=radius, transition=QUADRATURE)
        c = self.contrast(np.array([[0.0, 0.0], [radius, 0.0]]), lambda q: disc.weight(q, None))
        return float(c[1] / c[0])
