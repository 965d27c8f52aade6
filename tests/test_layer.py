"""The layer's surface operator (tissuesim.tissue.layer) against contact mechanics.

References, none of which shares code with the module: a numerical solution of
the layer's plane-strain equations (matrix exponential), quadrature of
Boussinesq's point load, Hertz, Sneddon's exact sphere and flat punch, the
square punch (King 1987), and the thin-layer correction of Hertz of
Dimitriadis et al. (2002). Elastic: the node law is linear, so the equivalent
depth ``x`` is the strain times ``H`` and the pressure is ``E x / H``.
"""

import math

import numpy as np
import pytest
from scipy.integrate import dblquad
from scipy.linalg import expm
from scipy.optimize import brentq

from tissuesim.errors import SceneError
from tissuesim.tissue.layer import (
    Layer,
    correction_point_response,
    rectangle_integral,
    shape_factor,
    surface_compliance,
)

E = 1e4  # [Pa]
H = 0.02  # [m] specimen height of the node law
THICK = 1.0  # [m]: a half-space for millimetre contacts


def _plane_strain_compliance(q, h, nu):
    """Surface depth under a unit pressure cos(qx) on a bonded layer (E = 1): the
    Navier equations for u_x = U(z) sin qx, u_z = W(z) cos qx integrated from the
    base (U = W = 0) by the matrix exponential, the surface tractions imposed."""
    mu, lam = 1 / (2 * (1 + nu)), nu / ((1 + nu) * (1 - 2 * nu))
    A = np.zeros((4, 4))  # state (U, W, U', W')
    A[0, 2] = A[1, 3] = 1
    A[2, 0], A[2, 3] = (lam + 2 * mu) * q * q / mu, (lam + mu) * q / mu
    A[3, 1], A[3, 2] = mu * q * q / (lam + 2 * mu), -(lam + mu) * q / (lam + 2 * mu)
    Y = expm(A * h)[:, 2:]  # the surface state for unit U', W' at the base
    shear = Y[2] - q * Y[1]  # sigma_xz / mu
    normal = lam * (q * Y[0] + Y[3]) + 2 * mu * Y[3]  # sigma_zz
    c = np.linalg.solve(np.array([shear, normal]), [0.0, -1.0])
    return -(Y[1] @ c)


@pytest.mark.parametrize("nu", [0.0, 0.3, 0.45, 0.499])
def test_compliance_equals_a_numerical_solution_of_the_layer_equations(nu):
    qh = np.array([0.01, 0.1, 0.5, 1.0, 2.0, 5.0])
    closed = surface_compliance(qh / 0.02, 0.02, nu)
    numeric = [_plane_strain_compliance(q / 0.02, 0.02, nu) for q in qh]
    assert np.allclose(closed, numeric, rtol=1e-8, atol=0)  # achieved 4e-12


def test_compliance_has_the_half_space_and_thin_layer_limits():
    h = 0.02
    for nu in (0.0, 0.3, 0.5):  # half-space: 2 (1 - nu^2) / q
        q = 30 / h
        assert surface_compliance(q, h, nu) == pytest.approx(2 * (1 - nu**2) / q, rel=1e-20)
    for nu in (0.0, 0.3, 0.45):  # thin: confined compression h / M
        confined = h * (1 + nu) * (1 - 2 * nu) / (1 - nu)
        assert surface_compliance(1e-4 / h, h, nu) == pytest.approx(confined, rel=1e-6)
    q = 1e-3 / h  # incompressible thin layer: lubrication, q^2 h^3 / E
    assert surface_compliance(q, h, 0.5) == pytest.approx(q * q * h**3, rel=1e-5)
    # the series branch below qh = 1 and the exponential one above meet
    assert shape_factor(np.array([1 - 1e-12]), 0.5) == pytest.approx(
        shape_factor(np.array([1.0]), 0.5), rel=1e-10
    )


@pytest.mark.parametrize("point", [(0.2, 0.05), (0.3, 0.1), (0.5, 0.5), (1.7, -0.4), (-3.0, 2.0)])
def test_the_rectangle_integral_equals_quadrature_of_the_point_load(point):
    a, b = 0.5, 0.3
    x, y = point
    quad, _ = dblquad(
        lambda eta, xi: 1 / math.hypot(x - xi, y - eta), -a, a, -b, b, epsabs=1e-11, epsrel=1e-11
    )
    assert rectangle_integral(x, y, a, b) == pytest.approx(quad, rel=1e-7)


def test_the_layer_correction_cancels_the_half_space_far_from_the_load():
    h = 0.02  # a bonded layer's response dies out within a few h; the half-space's does not
    ratio = [
        correction_point_response(np.array([r * h]), h, 0.5)[0] * math.pi * r * h / 0.75
        for r in (4, 8, 15)
    ]
    assert ratio[2] == pytest.approx(-1.0, abs=1e-4)  # achieved 1.7e-5 (2.8e-2 at 4 h)
    assert abs(ratio[0] + 1) > abs(ratio[1] + 1) > abs(ratio[2] + 1)


def test_the_fft_operator_equals_direct_summation_and_is_positive_definite(rng):
    n, cell = 12, 0.5e-3
    layer = Layer(n, n, cell, 0.01, 0.5, H)
    x = rng.normal(size=n * n)
    iy, ix = np.divmod(np.arange(n * n), n)
    dense = layer.kernel[np.abs(iy[:, None] - iy), np.abs(ix[:, None] - ix)]
    assert np.allclose(layer.apply(x), dense @ x, rtol=0, atol=1e-13 * np.abs(dense @ x).max())
    assert np.linalg.eigvalsh(dense).min() > 0


def _grid(n, cell):
    xs = (np.arange(n) - (n - 1) / 2) * cell
    X, Y = np.meshgrid(xs, xs)
    return X.ravel(), Y.ravel()


def _commit(x, active):
    """A linear spring pulls below zero strain."""
    pull = active & (x < 0)
    return pull if pull.any() else None


def press_elastic(layer, s):
    """Elastic contact under the surface ``s`` [m]: the force [N], the pressed nodes."""
    lower = np.zeros(layer.n)
    x = np.zeros(layer.n)

    def free_depth(mask):
        lower[mask] = 0.0  # a linear spring carries no force at zero strain

    u, active = layer.contact(s, x, np.isfinite(s) & (s > 0), lower, free_depth, _commit)
    return float((E / H * x).sum() * layer.cell**2), active, u


def paraboloid(X, Y, R, d):
    return d - (X * X + Y * Y) / (2 * R)


def test_a_paraboloid_on_a_thick_layer_gives_hertz_and_force_goes_as_sqrt_r():
    n, cell, d = 64, 0.1e-3, 0.2e-3
    layer = Layer(n, n, cell, THICK, 0.5, H)
    X, Y = _grid(n, cell)
    forces = {}
    for R in (2e-3, 8e-3):
        forces[R], active, _ = press_elastic(layer, paraboloid(X, Y, R, d))
        hertz = 4 / 3 * E / 0.75 * math.sqrt(R) * d**1.5
        assert forces[R] == pytest.approx(hertz, rel=0.01)  # achieved 0.08 %, 0.16 %
        assert active.sum() * cell**2 == pytest.approx(math.pi * R * d, rel=0.1)  # -1.3, +4.2 %
    assert forces[8e-3] / forces[2e-3] == pytest.approx(2.0, rel=0.01)  # achieved 0.08 %


def test_a_sphere_on_a_thick_layer_gives_sneddons_exact_solution():
    n, cell, R, d = 64, 0.1e-3, 3e-3, 0.5e-3  # d / R = 1/6: Hertz would be 1.6 % off
    layer = Layer(n, n, cell, THICK, 0.5, H)
    X, Y = _grid(n, cell)
    rho2 = X * X + Y * Y
    s = np.where(rho2 < R * R, d - (R - np.sqrt(np.maximum(R * R - rho2, 0))), -np.inf)
    force, _, _ = press_elastic(layer, s)
    a = brentq(lambda a: a / 2 * math.log((R + a) / (R - a)) - d, 1e-9, R * (1 - 1e-12))
    sneddon = E / 0.75 / 2 * ((a * a + R * R) * math.log((R + a) / (R - a)) - 2 * a * R)
    assert force == pytest.approx(sneddon, rel=0.01)  # achieved 0.18 %


def test_square_punches_go_as_their_size_with_kings_stiffness():
    n, cell, d = 96, 0.125e-3, 1e-5  # one grid: 16 and 64 cells across
    layer = Layer(n, n, cell, THICK, 0.5, H)
    X, Y = _grid(n, cell)
    forces = {}
    for side in (2e-3, 8e-3):
        on = (np.abs(X) < side / 2) & (np.abs(Y) < side / 2)
        forces[side], _, _ = press_elastic(layer, np.where(on, d, -np.inf))
        king = 1.012 * 2 * E / 0.75 * math.sqrt(side * side / math.pi) * d  # beta, King 1987
        assert forces[side] == pytest.approx(king, rel=0.05)  # achieved -1.0 %, +0.9 %
    # the columns' force would go as the area (16); the layer's goes as the size
    assert forces[8e-3] / forces[2e-3] == pytest.approx(4.0, rel=0.05)  # achieved 2.0 %


def test_a_circular_punch_on_a_thick_layer_gives_sneddon():
    n, cell, a, d = 96, 0.05e-3, 2e-3, 1e-5
    layer = Layer(n, n, cell, THICK, 0.5, H)
    X, Y = _grid(n, cell)
    force, _, _ = press_elastic(layer, np.where(X * X + Y * Y < a * a, d, -np.inf))
    assert force == pytest.approx(2 * a * E / 0.75 * d, rel=0.01)  # achieved -0.09 %


@pytest.mark.parametrize("chi", [0.1, 0.2, 0.3])  # achieved +0.2 %, +1.1 %, +2.8 %
def test_thin_layers_follow_dimitriadis_correction_of_hertz(chi):
    """Dimitriadis et al., Biophys. J. 82 (2002) 2798, bonded incompressible layer:
    F = 16 E / 9 R^1/2 d^3/2 (1 + 1.133 chi + 1.283 chi^2 + 0.769 chi^3 + 0.0975 chi^4),
    chi = sqrt(R d) / h, a series for small chi. Its first-order term is exact (a
    rigid shift of the layer under a small contact) and the layer gives it; the layer
    lies above the series by about 0.3 chi^2 (its contact radius grows past Hertz's,
    which the series keeps): the finite-element reference (test_layer_fem.py) decides."""
    R, d, n = 5e-3, 0.1e-3, 96
    a = math.sqrt(R * d)
    h = a / chi
    cell = 4 * a / n
    layer = Layer(n, n, cell, h, 0.5, H)
    X, Y = _grid(n, cell)
    force, _, _ = press_elastic(layer, paraboloid(X, Y, R, d))
    series = 1 + 1.133 * chi + 1.283 * chi**2 + 0.769 * chi**3 + 0.0975 * chi**4
    ratio = force / (16 * E / 9 * math.sqrt(R) * d**1.5 * series)
    assert abs(ratio - 1) < 0.03


def test_bad_geometry_is_refused():
    with pytest.raises(SceneError, match="Poisson"):
        Layer(8, 8, 1e-3, 0.02, 0.6, H)
    with pytest.raises(SceneError, match="two cells"):
        Layer(8, 8, 1e-3, 1.5e-3, 0.5, H)


def test_a_rigid_motion_of_a_held_contact_is_predicted_exactly():
    """A flat punch tilting and sinking over a contact set that holds: the prediction from
    the set's rigid-motion responses equals a fresh solve (and needs none)."""
    n, cell = 24, 0.25e-3
    X, Y = _grid(n, cell)
    on = (np.abs(X) < 2e-3) & (np.abs(Y) < 1.5e-3)

    def surface(d, tilt):  # a tilted plane over the punch face
        return np.where(on, d + tilt * X - 0.5 * tilt * Y, -np.inf)

    moving = Layer(n, n, cell, 0.01, 0.5, H)
    x = np.zeros(n * n)
    active = np.zeros(n * n, dtype=bool)
    lower = np.zeros(n * n)  # elastic: the free depth is 0
    for d, tilt in ((1e-5, 0.0), (2e-5, 0.0), (3e-5, 1e-4), (3.5e-5, 3e-4)):
        solves = moving.solves
        u, active = moving.contact(surface(d, tilt), x, active, lower, lambda m: None, _commit)
    assert moving.solves == solves  # the last step needed no solve
    x_fresh = np.zeros(n * n)
    fresh = Layer(n, n, cell, 0.01, 0.5, H)
    u_fresh, _ = fresh.contact(
        surface(3.5e-5, 3e-4), x_fresh, on, np.zeros(n * n), lambda m: None, _commit
    )
    assert np.abs(x - x_fresh).max() < 1e-8 * np.abs(x_fresh).max()  # achieved 2.5e-10
    assert np.abs(u - u_fresh).max() < 1e-8 * 3.5e-5  # achieved 9e-11


@pytest.mark.parametrize("nu, tolerance", [(0.0, 1e-5), (0.3, 1e-4), (0.45, 2e-3)])
def test_a_wide_load_on_a_thin_layer_compresses_it_as_confined_compression(nu, tolerance):
    """A uniform pressure over a patch 20 layers wide on a layer three cells thick: at the
    centre, the layer is in confined compression, u = p h (1 + nu)(1 - 2 nu) / ((1 - nu) E)
    (the thin-layer limit; the tabulated correction at its coarsest relative to h)."""
    n, cell = 64, 1e-3
    h = 3 * cell
    layer = Layer(n, n, cell, h, nu, H)
    strain = 1e-3  # p / E: the equivalent depth H strain everywhere
    u = layer.apply(np.full(n * n, strain * H)).reshape(n, n)
    confined = strain * h * (1 + nu) * (1 - 2 * nu) / (1 - nu)
    # achieved 5.7e-7, 8.1e-6, 6.2e-4 (nearly incompressible: the edges 32 cells away)
    assert u[n // 2, n // 2] == pytest.approx(confined, rel=tolerance)


def test_the_circulant_preconditioner_cuts_the_conjugate_gradient_iterations():
    """A 4 mm punch on 64 x 64 cells from rest: 9 iterations with the inverse of G's
    circulant as preconditioner, 33 without (an iteration count, not a time)."""
    n, cell = 64, 0.1e-3
    layer = Layer(n, n, cell, THICK, 0.5, H)
    X, Y = _grid(n, cell)
    on = (np.abs(X) < 2e-3) & (np.abs(Y) < 2e-3)
    press_elastic(layer, np.where(on, 1e-5, -np.inf))
    assert layer.iterations <= 12  # achieved 9


def test_the_compliance_at_zero_wavenumber_is_the_confined_compression():
    for nu in (0.0, 0.3, 0.5):
        confined = 0.02 * (1 + nu) * (1 - 2 * nu) / (1 - nu)
        assert surface_compliance(np.array([0.0]), 0.02, nu)[0] == pytest.approx(confined, abs=0)
        near = surface_compliance(np.array([1e-6 / 0.02]), 0.02, nu)[0]
        assert near == pytest.approx(confined, rel=1e-6, abs=1e-12)  # continuous at q = 0


def test_the_correction_at_a_distance_does_not_depend_on_the_others_asked_with_it():
    """One call for many distances equals one call each (its quadrature resolves the
    largest distance asked: 60 h here, a thin layer under a wide patch)."""
    h = 0.02
    r = np.array([0.0, 0.3 * h, 2 * h, 15 * h, 60 * h])
    together = correction_point_response(r, h, 0.5)
    alone = [correction_point_response(np.array([v]), h, 0.5)[0] for v in r]
    assert together == pytest.approx(alone, rel=1e-9, abs=1e-12)


def test_the_fast_fft_path_is_taken_and_equals_the_public_one(monkeypatch):
    """scipy's pocketfft binding called directly (scipy.fft's dispatch costs as much as a
    64 x 64 transform): checked once at import against scipy.fft; the public path stays
    as the fallback and gives the same operator."""
    from tissuesim.tissue import layer as layer_module

    assert layer_module._PP is not None  # this scipy offers the binding: the fast path
    x = np.random.default_rng(3).normal(size=20 * 20)
    fast = Layer(20, 20, 0.5e-3, 0.01, 0.5, H).apply(x)
    monkeypatch.setattr(layer_module, "_PP", None)
    public = Layer(20, 20, 0.5e-3, 0.01, 0.5, H).apply(x)
    assert np.abs(fast - public).max() <= 1e-13 * np.abs(public).max()
