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
"""

import functools
import math
from dataclasses import dataclass

import numpy as np

from tissuesim.active.press import PressSetup
from tissuesim.rheology.base import ModelParams
from tissuesim.simulate import simulate_batch
from tissuesim.tissue.regions import Disc

QUADRATURE = 0.2e-3
"""[m] spacing of the footprint's quadrature points (a third of a 32 x 32 grid's cell)."""

DT = 2e-4
"""[s] time step of the element simulation behind :func:`hold_force` (300 steps of the
60 ms ramp)."""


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


@dataclass(frozen=True, eq=False)
class Footprint:
    """The press's weights: quadrature ``offsets`` [m] ``(m, 2)`` around the press point
    and their normalised ``weights`` ``(m,)`` (summing to 1)."""

    offsets: np.ndarray
    weights: np.ndarray

    @classmethod
    @functools.cache  # one per tissue and press: every run of a benchmark shares it
    def of(cls, base: ModelParams, setup: PressSetup) -> "Footprint":
        """The footprint of ``setup``'s sphere on tissue ``base`` (module doc)."""
        R, d = setup.sphere, setup.depth
        rc = math.sqrt(max(2 * R * d - d * d, 0.0)) if d < R else R  # contact radius [m]
        n = int(math.ceil(rc / QUADRATURE))
        v = np.arange(-n, n + 1) * QUADRATURE
        gx, gy = np.meshgrid(v, v)
        r = np.hypot(gx, gy).ravel()
        keep = r < rc
        u = d - (R - np.sqrt(R * R - np.minimum(r[keep], R) ** 2))
        g = hold_force(base, setup, u)
        offsets = np.column_stack([gx.ravel()[keep], gy.ravel()[keep]])
        return cls(offsets, g / g.sum())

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
