"""The inclusions' outlines, fitted to the presses through the forward model of a press.

After the map has detected its inclusions (:mod:`tissuesim.active.estimate`), each is
modelled as a uniform disc, then an ellipse, of excess stiffness ``c`` over a background
plane of ``ln S``, and the presses are predicted by :class:`Footprint` (the press's
blur, from the tissue's own element law). The parameters minimise the presses' residuals
in ``ln S`` over their noise (scipy's ``least_squares``), from the map's own components;
the ellipse replaces the disc only where the Bayesian information criterion prefers it
(two more parameters), and one disc fewer where it prefers that (the map may split one
blurred inclusion in two). The outline is then the fitted shape itself, not a level of the
blurred map: the half maximum of the presses sits inside a 6-10 mm disc and outside a
2 mm one (:meth:`Footprint.edge_fraction`).

The fitted parameters' covariance is the Gauss-Newton one at the solution,
``(J^T J)^-1`` of the residuals' Jacobian (residuals over their noise), times the
reduced chi^2 where it exceeds 1: presses that the model misses by more than their noise
(a shape that is not an ellipse, a buried inclusion's changed blur, noise larger than
stated) widen it; presses that agree better than their noise do not narrow it.
:meth:`Fit.sample` draws shapes from it (the margin region of
:mod:`tissuesim.active.estimate`).
"""

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares

from tissuesim.active.footprint import QUADRATURE, Footprint
from tissuesim.tissue.regions import Ellipse

AXIS_BOUNDS = (0.25e-3, 10e-3)
"""[m] semi-axes allowed: from below a 32 x 32 grid's cell to the patch's half side."""

CONTRAST_BOUNDS = (0.02, 100.0)
"""Excess stiffness ``s - 1`` allowed: from below the map's least contrast (10 %) to
beyond the stiffest published lesion ratio (13-fold, Samani et al. 2007)."""

RADIUS_STARTS = (0.5, 1.0, 1.5)
"""Starts of each disc's radius, times the radius of the map's component (the fit has
local minima between a small stiff disc and a large soft one)."""


@dataclass(frozen=True, eq=False)
class Fit:
    """Fitted inclusions (``shapes``: regions whose ``stiffness_scale`` is ``1 + c``), the
    background plane ``(ln S_bg, d/dx, d/dy)`` [-, 1/m, 1/m] and the residuals' chi^2.

    ``theta``: the fitted parameters as the solver sees them (the plane's ``ln S_bg`` and
    slopes [1/mm], then per shape its centre [mm], ln semi-axes [ln mm], for an
    ``ellipse`` the second one and its angle [rad], and ln excess); ``cov``: their
    covariance (module doc); ``reduced_chi2``: chi^2 over the presses less the
    parameters (at least 1 degree of freedom)."""

    shapes: list
    plane: np.ndarray
    chi2: float
    theta: np.ndarray | None = None
    cov: np.ndarray | None = None
    reduced_chi2: float | None = None
    ellipse: bool = False

    def sample(self, n: int, rng: np.random.Generator) -> list[list]:
        """``n`` draws of the shapes (each a list like ``shapes``) from the normal
        distribution of ``theta`` with ``cov``, clipped to the fit's bounds (the shapes the
        fit itself may take: semi-axes 0.25-10 mm, excess 0.02-100)."""
        k = len(self.shapes)
        w, v = np.linalg.eigh(self.cov)  # cov may be singular: no Cholesky
        z = (rng.standard_normal((n, w.size)) * np.sqrt(np.clip(w, 0.0, None))) @ v.T
        lo, hi = _bounds(k, self.ellipse)
        return [_shapes(t, k, self.ellipse) for t in np.clip(self.theta + z, lo, hi)]


def _bounds(k: int, ellipse: bool) -> tuple[np.ndarray, np.ndarray]:
    """The bounds of ``theta`` (:class:`Fit`) for ``k`` discs or ellipses: the plane free,
    centres within +-20 mm, semi-axes :data:`AXIS_BOUNDS`, excess :data:`CONTRAST_BOUNDS`."""
    lo_a, hi_a = (math.log(b * 1e3) for b in AXIS_BOUNDS)
    lo_c, hi_c = (math.log(b) for b in CONTRAST_BOUNDS)
    if ellipse:
        per_lo, per_hi = (
            [-20.0, -20.0, lo_a, lo_a, -math.pi, lo_c],
            [20.0, 20.0, hi_a, hi_a, math.pi, hi_c],
        )
    else:
        per_lo, per_hi = [-20.0, -20.0, lo_a, lo_c], [20.0, 20.0, hi_a, hi_c]
    return np.array([-np.inf] * 3 + per_lo * k), np.array([np.inf] * 3 + per_hi * k)


def covariance(jac: np.ndarray, chi2: float) -> tuple[np.ndarray, float]:
    """The parameters' covariance from the Jacobian ``jac`` ``(n, p)`` of the residuals
    over their noise at the solution, and the reduced chi^2 it was inflated by where above
    1 (module doc); a pseudo-inverse where a parameter is not determined (the angle of a
    circle)."""
    n, p = jac.shape
    red = chi2 / max(n - p, 1)
    return np.linalg.pinv(jac.T @ jac, hermitian=True) * max(red, 1.0), red


def _shapes(theta: np.ndarray, k: int, ellipse: bool) -> list:
    per = 6 if ellipse else 4
    out = []
    for j in range(k):
        p = theta[3 + per * j : 3 + per * (j + 1)]
        cx, cy, la = p[0] * 1e-3, p[1] * 1e-3, p[2]
        lb, ang, lc = (p[3], p[4], p[5]) if ellipse else (la, 0.0, p[3])
        out.append(
            Ellipse(
                stiffness_scale=1.0 + math.exp(lc),
                center=(cx, cy),
                semi_axes=(math.exp(la) * 1e-3, math.exp(lb) * 1e-3),
                angle=ang,
                transition=QUADRATURE,  # a sharp edge, shared over one quadrature cell
            )
        )
    return out


def predict(
    shapes: list, plane: np.ndarray, footprint: Footprint, xy: np.ndarray, q=None
) -> np.ndarray:
    """``ln S`` [ln(N/m)] read by presses at ``xy`` [m] ``(n, 2)``: the plane plus the
    blurred excess of ``shapes`` (overlapping excesses add); ``q``: the presses'
    quadrature points, if known (:meth:`Footprint.quadrature`)."""
    q = footprint.quadrature(xy) if q is None else q
    e = sum((s.stiffness_scale - 1.0) * s.weight(q, None) for s in shapes)
    c = footprint.read(e) if shapes else 0.0
    return plane[0] + xy @ plane[1:] + np.log1p(c)


def fit(
    presses,
    footprint: Footprint,
    starts: list,
    plane: np.ndarray,
    sd: np.ndarray,
    radius_starts: tuple = RADIUS_STARTS,
) -> Fit:
    """Inclusions fitted to ``presses`` (module doc): ``starts`` per inclusion its centre
    [m], radius [m] and contrast, each radius tried times every ``radius_starts``;
    ``plane`` the background's start; ``sd`` each press's noise of ``ln S``."""
    xy = np.array([(p.x, p.y) for p in presses])
    q = footprint.quadrature(xy)
    y = np.log([p.stiffness for p in presses])
    bic = math.log(len(presses))  # chi^2 a parameter must buy (Bayesian information)

    def residuals(theta, k, ellipse):
        pl = np.array([theta[0], theta[1] * 1e3, theta[2] * 1e3])  # slopes per mm
        return (predict(_shapes(theta, k, ellipse), pl, footprint, xy, q) - y) / sd

    def solve(theta0, k, ellipse):  # the solution, its chi^2 and Jacobian
        lo, hi = _bounds(k, ellipse)
        theta0 = np.clip(theta0, lo + 1e-9, hi - 1e-9)
        r = least_squares(residuals, theta0, bounds=(lo, hi), args=(k, ellipse))
        return r.x, float(2 * r.cost), r.jac

    pl0 = [plane[0], plane[1] * 1e-3, plane[2] * 1e-3]
    best = None
    for f in radius_starts:  # discs
        theta0 = list(pl0)
        for centre, radius, contrast in starts:
            la = math.log(max(f * radius, AXIS_BOUNDS[0]) * 1e3)
            theta0 += [centre[0] * 1e3, centre[1] * 1e3, la, math.log(max(contrast, 0.05))]
        trial = solve(np.array(theta0), len(starts), False)
        if best is None or trial[1] < best[1]:
            best = trial
    x, chi2, jac = best
    # fewer discs where BIC prefers it: the map may split one blurred inclusion in two
    k = len(starts)
    while k > 1:
        trials = []
        for j in range(k):
            keep = np.r_[0:3, [3 + 4 * i + m for i in range(k) if i != j for m in range(4)]]
            trials.append(solve(x[keep], k - 1, False))
        xj, chi2j, jacj = min(trials, key=lambda t: t[1])
        if chi2j - chi2 > 4 * bic:
            break
        x, chi2, jac, k = xj, chi2j, jacj, k - 1
    # an ellipse per inclusion, from its disc, where BIC prefers its 2 more parameters
    theta0 = list(x[:3])
    for j in range(k):
        cx, cy, la, lc = x[3 + 4 * j : 7 + 4 * j]
        theta0 += [cx, cy, la + 0.1, la - 0.1, 0.0, lc]
    xe, chi2e, jace = solve(np.array(theta0), k, True)
    ellipse = chi2 - chi2e > 2 * k * bic
    theta, chi2, jac = (xe, chi2e, jace) if ellipse else (x, chi2, jac)
    cov, red = covariance(jac, chi2)
    return Fit(
        _shapes(theta, k, ellipse),
        np.array([theta[0], theta[1] * 1e3, theta[2] * 1e3]),
        chi2,
        theta,
        cov,
        red,
        ellipse,
    )


def boundary_level(f: Fit, footprint: Footprint, plane: np.ndarray | None = None, n: int = 32):
    """The excess of ``ln S`` over the background ``plane`` (default the fit's) that a
    press on the fitted outlines reads (the mean over ``n`` points of each): the level of
    the presses' map that the boundary sits at, from the forward model, not a fraction of
    the peak."""
    plane = f.plane if plane is None else plane
    pts = []
    for s in f.shapes:
        t = np.linspace(0.0, 2 * math.pi, n, endpoint=False)
        (a, b), c, sn = s.semi_axes, math.cos(s.angle), math.sin(s.angle)
        u, v = a * np.cos(t), b * np.sin(t)
        pts.append(np.column_stack([s.center[0] + c * u - sn * v, s.center[1] + sn * u + c * v]))
    xy = np.concatenate(pts)
    return float(np.mean(predict(f.shapes, f.plane, footprint, xy) - plane[0] - xy @ plane[1:]))
