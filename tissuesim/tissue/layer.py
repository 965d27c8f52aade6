"""The tissue as a layer of its material: a bonded elastic layer's surface compliance.

The thesis's distributed model puts an independent column under every surface
cell (section 4.3.3) and names the missing lateral transmission as its
limitation. Here the surface belongs to a layer of thickness ``h`` bonded to a
rigid base, pressed by a frictionless indenter, made of the identified material
(docs/layer.md has the derivations and the checks).

The surface operator
--------------------
A pressure ``p`` on the surface of an elastic layer (Young's modulus ``E``,
Poisson's ratio ``nu``) bonded to a rigid base displaces it, in Fourier space,
by ``u(q) = C(q) p(q) / E`` with

.. math::

    C(q) = \\frac{2 (1 - \\nu^2)}{q}\\,
           \\frac{\\kappa \\sinh 2qh - 2qh}{\\kappa \\cosh 2qh + 2 (qh)^2 + (1 + \\kappa^2)/2},
    \\qquad \\kappa = 3 - 4\\nu

(frictionless surface, bonded base; e.g. Persson, J. Phys.: Condens. Matter 24,
095008, 2012; Carbone and Mangialardi, J. Mech. Phys. Solids 56, 684, 2008).
It tends to the half-space's ``2 (1 - nu^2) / q`` for ``qh >> 1`` and to the
thin layer's ``h (1 + nu)(1 - 2 nu) / (1 - nu)`` (confined compression) for
``qh << 1``; an incompressible thin layer gives ``q^2 h^3`` (lubrication). The
tests check both limits and the formula itself against a numerical solution of
the layer's equations.

On the grid, pressure is uniform over each square cell and displacement is
taken at the nodes (the cell centres): the influence of one cell on a node is
the half-space's closed form for a uniformly loaded rectangle (Love 1929) plus
the layer's correction, the Hankel transform of ``C - C_halfspace`` (smooth on
the scale of ``h``), averaged over the cell by Gauss quadrature. The operator
acts by zero-padded FFT over the patch: the layer continues beyond the patch
with no load on it, with no periodic images.

The material
------------
The plate test that identifies the tissue is uniaxial: the specific
parameters (per m^2, Eq. 4.9) give the stress against the depth ``x`` on a
specimen of height ``H`` (strain ``x / H``). Each node carries that uniaxial
law of its cell; its *equivalent depth* ``x_i = H eps_i`` is the strain that
the layer's elastic operator (for ``E = 1``) reads from the surface:
``u = G x`` with ``G = K / H`` (``K`` the influence of unit strain). For a
linear viscoelastic material with one relaxation function (a constant Poisson
ratio) this is exact by the correspondence principle (Lee and Radok 1960;
Ting 1966); for the progressive springs it is an approximation (the local
stress-strain law applied to a pseudo-elastic strain field): docs/layer.md
measures its error. The columns model is the limit ``G = I`` (a layer with
``nu = 0`` and no lateral transmission).

Contact each step: a node under the indenter follows its surface; a free node
carries no pressure, so its equivalent depth is the free depth where its
element force is zero (the kernel's :func:`~tissuesim.rheology.kernel.free_depth`).
Since the law is local and ``G`` linear, the contact set's equivalent depths
solve a *linear* system, ``G_AA x_A = s_A - G_AF x_F``; an active set adds
penetrating nodes and releases pulling ones (:meth:`Layer.solve`).
"""

import math
from functools import lru_cache

import numpy as np
import scipy.fft as sfft
from numba import njit

from tissuesim.errors import SceneError, SimulationError

GAUSS_POINTS = 6
"""Gauss-Legendre points per side when averaging the layer correction over a cell."""

HANKEL_XMAX = 40.0
"""Upper end of the correction's Hankel integral in ``qh`` (``S - 1`` decays as
``x^2 exp(-2x)``: below 1e-30 there)."""

CG_ITERATIONS = 400
"""Conjugate-gradient iterations allowed for one linear solve."""

CG_TOLERANCE = 1e-10
"""Residual allowed on the contact set, relative to the deepest indenter surface [-]."""

DEPTH_FLOOR = 1e-9
"""[m] the least depth the residual is relative to (so at most 1e-19 m is asked of it):
a nanometre, far below any indentation that matters, far above underflow."""

ACTIVE_SET_ITERATIONS = 60

REFRESH_STEPS = 200
"""Every this many rigid-motion predictions, the step is solved afresh (no drift)."""


# ------------------------------------------------------------------- physics
def _kappa(poisson: float) -> float:
    return 3.0 - 4.0 * poisson


def shape_factor(x: np.ndarray, poisson: float) -> np.ndarray:
    """``S(qh) = C(q) q / (2 (1 - nu^2))``: the layer's compliance over the half-space's
    (0 at ``qh = 0`` for ``nu = 1/2``, 1 for ``qh -> inf``), for ``x = qh >= 0``."""
    x = np.asarray(x, dtype=float)
    k = _kappa(poisson)
    out = np.empty_like(x)
    big = x >= 1.0
    xb = x[big]
    e = np.exp(-2.0 * xb)  # the hyperbolic functions over e^(2x), stable for any x
    num = k * (1.0 - e * e) - 4.0 * xb * e
    out[big] = num / (k * (1.0 + e * e) + (4 * xb * xb + 1 + k * k) * e)
    xs = x[~big]  # kappa sinh(2x) - 2x = (kappa - 1) 2x + kappa (sinh 2x - 2x): no cancellation
    z = 2.0 * xs
    z2 = z * z
    series = z * z2 / 6.0 * (1 + z2 / 20 * (1 + z2 / 42 * (1 + z2 / 72 * (1 + z2 / 110))))
    # the series (truncated after z^11: below 1e-16 of it for z < 0.5) where sinh z - z
    # would cancel, the function itself beyond (it loses at most two digits there)
    sinh_minus = np.where(z < 0.5, series, np.sinh(z) - z)
    num = (k - 1.0) * z + k * sinh_minus
    out[~big] = num / (k * np.cosh(z) + 2 * xs * xs + (1 + k * k) / 2)
    return out


def surface_compliance(q: np.ndarray, thickness: float, poisson: float) -> np.ndarray:
    """``C(q)`` [m]: surface displacement per unit pressure and unit Young's modulus of
    a layer of ``thickness`` [m] bonded to a rigid base, at wavenumbers ``q`` [rad/m]
    (``q = 0``: the confined-compression limit)."""
    q = np.asarray(q, dtype=float)
    out = np.empty_like(q)
    zero = q == 0.0
    nu = poisson
    out[zero] = thickness * (1 + nu) * (1 - 2 * nu) / (1 - nu)
    qs = q[~zero]
    out[~zero] = 2 * (1 - nu * nu) / qs * shape_factor(qs * thickness, nu)
    return out


def rectangle_integral(x, y, a: float, b: float) -> np.ndarray:
    """``int int 1/rho`` [m] over the rectangle ``|xi| <= a, |eta| <= b`` [m], ``rho`` the
    distance to the point ``(x, y)``: the half-space's displacement under a uniform unit
    pressure is ``(1 - nu^2) / (pi E)`` times it (Boussinesq, integrated by Love 1929)."""

    def prim(X, Y):  # d2/dXdY of X asinh(Y/|X|) + Y asinh(X/|Y|) is 1/sqrt(X^2 + Y^2)
        ax, ay = np.abs(X), np.abs(Y)
        fx = X * np.arcsinh(Y / np.where(ax == 0.0, 1.0, ax))  # X asinh(Y/|X|) -> 0 at X = 0
        fy = Y * np.arcsinh(X / np.where(ay == 0.0, 1.0, ay))
        return fx + fy

    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    return prim(x + a, y + b) - prim(x - a, y + b) - prim(x + a, y - b) + prim(x - a, y - b)


def correction_point_response(r: np.ndarray, thickness: float, poisson: float) -> np.ndarray:
    """The layer's displacement minus the half-space's [1/m] at distances ``r`` [m] from
    a unit point force, for ``E = 1``: the Hankel transform of ``C - C_halfspace``,
    ``(1 - nu^2) / (pi h) int_0^inf (S(x) - 1) J0(x r / h) dx``."""
    from scipy.special import j0

    r = np.atleast_1d(np.asarray(r, dtype=float))
    rho_max = float(r.max()) / thickness if r.size else 0.0
    # composite Gauss-Legendre: panels short enough for J0's oscillation at the largest r
    width = min(1.0, 1.0 / max(rho_max, 1e-12))
    panels = int(math.ceil(HANKEL_XMAX / width))
    gx, gw = np.polynomial.legendre.leggauss(12)
    edges = np.linspace(0.0, HANKEL_XMAX, panels + 1)
    half = 0.5 * np.diff(edges)
    xs = (edges[:-1, None] + half[:, None] * (gx[None, :] + 1.0)).ravel()
    ws = (half[:, None] * gw[None, :]).ravel() * (shape_factor(xs, poisson) - 1.0)
    out = np.empty_like(r)
    chunk = max(1, 4_000_000 // xs.size)
    for start in range(0, r.size, chunk):
        rr = r[start : start + chunk] / thickness
        out[start : start + chunk] = j0(np.outer(rr, xs)) @ ws
    return (1 - poisson**2) / (math.pi * thickness) * out


@lru_cache(maxsize=8)
def influence(nx: int, ny: int, cell: float, thickness: float, poisson: float) -> np.ndarray:
    """Displacement [m] of node ``(i, j)`` cells away from a cell under unit strain
    (pressure over ``E``), ``(ny, nx)`` for offsets ``0 <= j < ny``, ``0 <= i < nx`` (the
    kernel is even in both). Cached: the layer's operator is built once per geometry."""
    iy, ix = np.meshgrid(np.arange(ny), np.arange(nx), indexing="ij")
    X, Y = ix * cell, iy * cell
    half = 0.5 * cell
    hs = (1 - poisson**2) / math.pi * rectangle_integral(X, Y, half, half)
    # the correction is smooth on the scale of h: Gauss points over the source cell
    g, w = np.polynomial.legendre.leggauss(GAUSS_POINTS)
    gx, gy = np.meshgrid(g * half, g * half)
    wq = np.outer(w, w).ravel() * half * half
    R = np.hypot(X[..., None] - gx.ravel(), Y[..., None] - gy.ravel())
    # tabulated and interpolated: the correction varies on the scale of h, the table's
    # spacing is h / 16 at most (cubic interpolation error below 1e-9 of its value)
    from scipy.interpolate import CubicSpline

    step = min(thickness / 16.0, cell / 2.0)
    r_tab = np.arange(0.0, float(R.max()) + 2 * step, step)
    table = CubicSpline(
        r_tab,
        correction_point_response(r_tab, thickness, poisson),
        bc_type=((1, 0.0), "not-a-knot"),
    )
    dw = table(R)
    return hs + dw @ wq


# ------------------------------------------------------------------ operator
def _pocketfft():
    """scipy's pocketfft binding, called directly: scipy.fft's dispatch costs about
    20 us a call, as much as a 64 x 64 transform. Used only if it gives what the public
    functions give (checked once); None otherwise."""
    try:
        from scipy.fft._pocketfft import pypocketfft as pp

        a = np.random.default_rng(0).random((6, 8))
        spec = pp.r2c(a, (0, 1), True, 0, None, 1)
        back = pp.c2r(spec, (0, 1), 8, False, 2, None, 1)
        if np.allclose(spec, sfft.rfft2(a)) and np.allclose(back, a):
            return pp
    except Exception:  # noqa: BLE001 - any change of the private binding: use the public one
        pass
    return None


_PP = _pocketfft()


class _Convolution:
    """A real circular convolution on a fixed grid, by its transfer function ``hat``
    (``rfft2`` layout), with its buffers allocated once."""

    def __init__(self, shape: tuple[int, int], hat: np.ndarray):
        self.shape, self.hat = shape, hat
        self.grid = np.zeros(shape)
        self._spec = np.empty(hat.shape, dtype=complex)

    def __call__(self) -> np.ndarray:
        """Convolve :attr:`grid` in place (and return it)."""
        if _PP is None:
            self.grid[:] = sfft.irfft2(sfft.rfft2(self.grid) * self.hat, s=self.shape)
            return self.grid
        _PP.r2c(self.grid, (0, 1), True, 0, self._spec, 1)
        self._spec *= self.hat
        _PP.c2r(self._spec, (0, 1), self.shape[1], False, 2, self.grid, 1)
        return self.grid


class Layer:
    """The surface operator ``u = G x`` of a layer under a grid, and its contact solve.

    Args:
        nx, ny: nodes; cell: node spacing [m]; thickness: layer thickness ``h`` [m];
        poisson: Poisson's ratio (0 to 1/2); specimen_height: ``H`` [m], the height of
        the specimen whose uniaxial law the elements carry (``G = K / H``).
    """

    def __init__(
        self,
        nx: int,
        ny: int,
        cell: float,
        thickness: float,
        poisson: float,
        specimen_height: float,
    ):
        if not 0.0 <= poisson <= 0.5:
            raise SceneError(f"Poisson's ratio must be in [0, 0.5], got {poisson}")
        if not thickness >= 2 * cell:
            raise SceneError(
                f"the layer ({thickness * 1e3:g} mm) must be at least two cells "
                f"({2 * cell * 1e3:g} mm) thick"
            )
        self.nx, self.ny, self.n, self.cell = nx, ny, nx * ny, cell
        self.thickness, self.poisson, self.height = thickness, poisson, specimen_height
        k = influence(nx, ny, cell, thickness, poisson) / specimen_height
        self.kernel = k
        # the even kernel on the zero-padded (2ny, 2nx) grid: a circular convolution there
        # is the linear one over the patch (offsets nx and ny never occur: left 0)
        jy, jx = np.arange(2 * ny), np.arange(2 * nx)
        oy, ox = np.minimum(jy, 2 * ny - jy), np.minimum(jx, 2 * nx - jx)
        inside = (oy < ny)[:, None] & (ox < nx)[None, :]
        wrapped = k[np.minimum(oy, ny - 1)[:, None], np.minimum(ox, nx - 1)[None, :]]
        full = np.where(inside, wrapped, 0.0)
        self._G = _Convolution(full.shape, sfft.rfft2(full))
        # preconditioner: the inverse of G's patch-periodic (Strang) circulant
        jy, jx = np.arange(ny), np.arange(nx)
        strang = k[np.minimum(jy, ny - jy)[:, None], np.minimum(jx, nx - jx)[None, :]]
        lam = sfft.rfft2(strang).real
        self._P = _Convolution(strang.shape, 1.0 / np.maximum(lam, 1e-3 * float(lam.max())))
        gx, gy = np.meshgrid(np.arange(nx) - (nx - 1) / 2, np.arange(ny) - (ny - 1) / 2)
        # the rigid motions over the grid (1, x, y), x and y in cells: a scaled basis
        self._basis = np.column_stack([np.ones(self.n), gx.ravel(), gy.ravel()])
        n = self.n
        # z ~ G_AA^-1 1_A (0 off the set): the equivalent depths [-] per unit depth of a
        # flat indenter over the contact set (the contact's stiffness on the arm is
        # dF/dd = sum k_i z_i), exact once the set has held for a step (the rigid
        # motions' response); while it changes, the last one known (0 before any)
        self.response = np.zeros(nx * ny)
        self._target, self._reach = np.zeros(n), np.zeros(n, dtype=np.bool_)
        self._free = np.zeros(n, dtype=np.bool_)
        self._press = np.zeros(n, dtype=np.bool_)
        # the last step: target, lower bounds, pressed set, surface, equivalent depths
        self._last_target, self._last_lower = np.zeros(n), np.zeros(n)
        self._last_active = np.zeros(n, dtype=np.bool_)
        self._last_u, self._last_x = np.zeros(n), np.zeros(n)
        self._has_last = False
        self._steady_steps = 0  # steps the contact set has held
        self._rigid_cache = None  # (active, (gram_inv, Z, U)): the last rigid responses
        self._predictions = 0
        self.series = np.zeros(n)  # series compliance of partly covered cells [-]
        self._fraction = np.ones(n)  # their covered fractions
        self._series_changed = False
        self.iterations = 0  # conjugate-gradient iterations so far (for benchmarks)
        self.solves = 0

    def set_series(self, fraction: np.ndarray) -> None:
        """The cells' covered fractions ``f`` (1: whole, as by default): a cell the
        indenter covers in part presses with ``f`` of its area, which the contact sees as
        a compliance in series with the cell, ``c = G_jj (1 - f) / f`` (0 for a whole
        cell, unbounded as ``f -> 0``), so that the force is continuous in the indenter's
        lateral position (docs/layer.md)."""
        self._series_changed = not _same(fraction, self._fraction)
        if self._series_changed:
            self._fraction[:] = fraction
            with np.errstate(divide="ignore", invalid="ignore"):
                c = self.kernel[0, 0] * (1.0 - fraction) / fraction
            self.series[:] = np.where(fraction > 0, c, 0.0)
            self._rigid_cache = None  # the set's rigid responses include it

    def apply(self, x: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """``G x``: surface depths [m] from equivalent depths ``x`` [m], ``(n,)``."""
        out = np.empty(self.n) if out is None else out
        if not x.any():  # a surface at rest (before the indenter touches): no transform
            out[:] = 0.0
            return out
        g = self._G.grid
        g[:] = 0.0
        g[: self.ny, : self.nx] = x.reshape(self.ny, self.nx)
        self._G()
        out.reshape(self.ny, self.nx)[:] = g[: self.ny, : self.nx]
        return out

    def _precondition(self, r: np.ndarray, active: np.ndarray) -> np.ndarray:
        self._P.grid.ravel()[:] = r
        return np.where(active, self._P().ravel(), 0.0)

    def solve_set(self, active: np.ndarray, s: np.ndarray, x: np.ndarray) -> np.ndarray:
        """Equivalent depths on ``active`` [m] such that ``(G x)_A + c_A x_A = s_A`` (``c``
        the series compliance of partly covered cells, :meth:`set_series`), the others
        held at their value in ``x`` (updated in place, warm start on ``active``); returns
        ``G x`` [m]. Conjugate gradients on the contact set, preconditioned by the
        inverse of G's circulant."""
        self.solves += 1
        c = self.series
        u = self.apply(x)
        r = np.where(active, s - u - c * x, 0.0)
        # floored: at first touch on a node the target there is 0, and a tolerance of
        # 1e-310 m sent the iteration into underflow (0 / 0)
        scale = max(float(np.max(np.abs(np.where(active, s, 0.0)))), DEPTH_FLOOR)
        tol = CG_TOLERANCE * scale
        if np.max(np.abs(r)) <= tol:
            return u
        z = self._precondition(r, active)
        p = z
        rz = float(r @ z)
        gp = np.empty(self.n)
        for _ in range(CG_ITERATIONS):
            self.apply(p, gp)
            gp += c * p
            self.iterations += 1
            gp[~active] = 0.0  # the product restricted to the set; u gets it whole
            alpha = rz / float(p @ gp)
            x += alpha * p
            r -= alpha * gp
            if np.max(np.abs(r)) <= tol:
                return self.apply(x, u)  # afresh: no drift of u over the iterations
            z = self._precondition(r, active)
            rz, rz_old = float(r @ z), rz
            p = z + (rz / rz_old) * p
        raise SimulationError("the layer's contact solve did not converge")

    def contact(
        self,
        s: np.ndarray,
        x: np.ndarray,
        active: np.ndarray,
        lower: np.ndarray,
        free_depth,
        commit,
    ) -> tuple[np.ndarray, np.ndarray]:
        """The contact of this step under the indenter surface ``s`` [m] (``-inf`` where
        there is none): equivalent depths ``x`` [m] (updated in place; its values on
        ``active`` are the warm start) such that the surface ``u = G x`` is not above
        ``s``, equal to it where the indenter presses, and every other node carries no
        force (``x`` = its free depth). ``free_depth(mask)`` fills ``lower`` [m] with
        the free depths of the nodes in ``mask``; ``commit(x, active)`` steps the
        elements to ``x`` and returns None, or, if nodes of ``active`` would pull there,
        returns them and steps nothing. Returns ``(u, active)``: the surface depths [m]
        and the pressed nodes.

        A contact set that stays as it was is the common case (a held or slowly moving
        indenter). There the change of the indenter's surface is split into a rigid
        motion (a plane over the set: vertical, two tilts) and a remainder; the set's
        responses to the three motions are kept (:meth:`_rigid`), so that a step whose
        remainder and free nodes are unchanged costs no solve at all (a flat punch under
        an arm's jitter), and any other starts from that prediction.

        Raises:
            SimulationError: the contact set or a linear solve did not settle.
        """
        active = active.copy()
        target, free = self._target, self._free
        scale = _prepare(s, target, self._reach, active, free)
        free_depth(free)
        np.copyto(x, lower, where=free)
        tol = 10 * CG_TOLERANCE * max(scale, 1e-300)
        u = self._predict(target, x, active, lower, tol)
        for _ in range(ACTIVE_SET_ITERATIONS):
            if u is None:
                u = self.solve_set(active, target, x)
            if _penetrated(self._reach, active, u, target, tol, self._press):
                active |= self._press  # pressed from their free depth on
                u = None
                continue
            release = commit(x, active)
            if release is None:
                self._remember(target, lower, active, u, x)
                return u, active
            free_depth(release)  # pulled: free again, at their free depth
            x[release] = lower[release]
            active &= ~release
            u = None
        raise SimulationError("the layer's contact set did not settle")

    # ---------------------------------------------- the rigid-motion prediction
    def _remember(self, target, lower, active, u, x) -> None:
        last = (self._last_target, self._last_lower, self._last_active, self._last_u, self._last_x)
        steady = _keep(target, lower, active, u, x, *last) and self._has_last
        self._steady_steps = self._steady_steps + 1 if steady else 0
        self._has_last = True

    def _predict(self, target, x, active, lower, tol) -> np.ndarray | None:
        """The surface ``G x`` [m] if the rigid-motion prediction solves this step
        exactly (``x`` updated), else None (``x`` warm-started by the prediction)."""
        if not self._has_last or not _same(active, self._last_active) or self._series_changed:
            return None
        rigid = self._rigid(active)
        if rigid is None:
            return None
        gram_inv, Z, U = rigid
        self._predictions += 1
        u = np.empty(self.n)
        last = (self._last_target, self._last_lower, self._last_x, self._last_u)
        exact = _rigid_prediction(
            target, lower, active, self._basis, gram_inv, Z, U, *last, x, u, tol
        )
        return u if exact and self._predictions % REFRESH_STEPS != 0 else None

    def _rigid(self, active: np.ndarray):
        """For the contact set ``active`` (once it has held for a step): the inverse of
        the Gram matrix of the rigid motions' basis (1, x, y) over the set, the set's
        equivalent depths ``Z = G_AA^-1 W`` (0 off the set) and the surface ``U = G Z``
        they give; None while the set is new."""
        cached = self._rigid_cache
        if cached is not None and _same(cached[0], active):
            return cached[1]
        if self._steady_steps < 1 or not active.any():
            return None
        basis = self._basis.copy()
        W = basis[active]
        if np.linalg.cond(W.T @ W) > 1e12:  # a set on one line: the tilts are undetermined
            basis[:, 1:] = 0.0
            W = basis[active]
        gram_inv = np.linalg.pinv(W.T @ W)
        Z, U = np.zeros((self.n, 3)), np.zeros((self.n, 3))
        for j in range(3):
            if W[:, j].any():
                z = np.zeros(self.n)
                U[:, j] = self.solve_set(active, basis[:, j], z)
                Z[:, j] = z
        entry = (gram_inv, Z, U)
        self._rigid_cache = (active.copy(), entry)
        self.response[:] = Z[:, 0]
        return entry


# ------------------------------------------------------- compiled bookkeeping
# (nothing here calls compiled code of another module, so numba's cache stays sound)
@njit(cache=True)
def _prepare(s, target, reach, active, free):
    """``target`` = ``s`` where finite (0 else), ``reach`` = finite, ``active &= reach``,
    ``free`` = not ``active``; returns the largest ``|target|`` [m]."""
    scale = 0.0
    for i in range(s.shape[0]):
        ok = math.isfinite(s[i])
        reach[i] = ok
        target[i] = s[i] if ok else 0.0
        active[i] = active[i] and ok
        free[i] = not active[i]
        scale = max(scale, abs(target[i]))
    return scale


@njit(cache=True)
def _keep(target, lower, active, u, x, last_target, last_lower, last_active, last_u, last_x):
    """Copy this step's arrays into the last step's; returns whether ``active`` is the
    last step's set."""
    same = True
    for i in range(target.shape[0]):
        same = same and active[i] == last_active[i]
        last_target[i], last_lower[i], last_active[i] = target[i], lower[i], active[i]
        last_u[i], last_x[i] = u[i], x[i]
    return same


@njit(cache=True)
def _same(a, b):
    for i in range(a.shape[0]):
        if a[i] != b[i]:
            return False
    return True


@njit(cache=True)
def _penetrated(reach, active, u, target, tol, press):
    """``press``: the free nodes the indenter reaches whose surface is above it; any?"""
    found = False
    for i in range(u.shape[0]):
        p = reach[i] and not active[i] and u[i] < target[i] - tol
        press[i] = p
        found = found or p
    return found


@njit(cache=True)
def _rigid_prediction(
    target, lower, active, basis, gram_inv, Z, U, last_target, last_lower, last_x, last_u, x, u, tol
):
    """The rigid motion ``c`` that fits the change of the indenter's surface over the
    pressed set (least squares); ``x = last_x + Z c`` on the set; ``u = last_u + U c`` and
    True if that solves the step exactly (no remainder beyond ``tol`` [m], the free
    nodes' bounds unchanged), False otherwise."""
    n, m = target.shape[0], basis.shape[1]
    b = np.zeros(m)
    for i in range(n):
        if active[i]:
            ds = target[i] - last_target[i]
            for j in range(m):
                b[j] += basis[i, j] * ds
    c = gram_inv @ b
    exact = True
    for i in range(n):
        if active[i]:
            fit, xi = 0.0, last_x[i]
            for j in range(m):
                fit += basis[i, j] * c[j]
                xi += Z[i, j] * c[j]
            exact = exact and abs(target[i] - last_target[i] - fit) <= tol
            x[i] = xi
        else:
            exact = exact and lower[i] == last_lower[i]
    if exact:
        for i in range(n):
            ui = last_u[i]
            for j in range(m):
                ui += U[i, j] * c[j]
            u[i] = ui
    return exact
