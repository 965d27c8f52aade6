"""Checks of the independent FEM indentation reference ``tests/fem_layer.py``.

Each tolerance carries, in a comment, the value achieved when it was set (2026-12-21, skfem
12.0.2). Closed forms used here (Hertz, Sneddon, Lee-Radok, Dimitriadis) are written out in this
file; nothing comes from ``tissuesim``.
"""

import fem_layer
import numpy as np
import pytest
from scipy.integrate import quad

R = 1e-2  # sphere radius [m]
D_MAX = 1e-4  # sphere depth [m]: a = sqrt(R d) = 1 mm
A_PUNCH = 1e-3  # punch radius [m]
E0 = 1e4  # Young modulus [Pa]
PRONY = ((1e4, 0.5), (5e3, 5.0))  # (E_j [Pa], tau_j [s])
E_INF = 5e3  # [Pa]
THICK = 2.0  # "half-space" layer thickness [m] = 2000 contact radii


def hertz_force(d, nu, E=E0):
    return 4.0 / 3.0 * E / (1.0 - nu**2) * np.sqrt(R) * np.asarray(d) ** 1.5


def sneddon_force(d, nu, E=E0, a=A_PUNCH):
    return 2.0 * a * E * np.asarray(d) / (1.0 - nu**2)


def relax(t):
    return E_INF + sum(e * np.exp(-t / tau) for e, tau in PRONY)


def dimitriadis_bonded(chi):
    # Dimitriadis et al. 2002, bonded, nu = 0.5. First two coefficients checked by derivation:
    # alpha0 = -(1.2876 - 1.4678 nu + 1.3442 nu^2)/(1 - nu) = -1.7795 at nu = 0.5,
    # -2 alpha0/pi = 1.1330 and 4 alpha0^2/pi^2 = 1.2834.
    return 1 + 1.133 * chi + 1.283 * chi**2 + 0.769 * chi**3 + 0.0975 * chi**4


def ramp(n=11):
    t = np.linspace(0.0, 1.0, n)
    return t, D_MAX * t


# ----------------------------------------------------------------------------- half space


@pytest.mark.parametrize("nu", [0.5, 0.3])
def test_hertz_half_space(nu):
    t, d = ramp()
    res = fem_layer.indent("sphere", R, t, d, THICK, E0, nu=nu)
    ok = d >= 0.2 * D_MAX
    err_f = np.abs(res.force[ok] / hertz_force(d[ok], nu) - 1).max()
    err_a = np.abs(res.contact_radius[ok] / np.sqrt(R * d[ok]) - 1).max()
    assert err_f < 0.003  # achieved 0.038 % (nu = 0.5), 0.045 % (nu = 0.3)
    # node spacing a/40 at d_max; (r - a)^1.5 gap fit between the last contact and first free node
    assert err_a < 0.012  # achieved 0.52 % (nu = 0.5), 0.46 % (nu = 0.3)
    assert res.force[0] == 0.0 and res.contact_radius[0] == 0.0


@pytest.mark.parametrize("nu", [0.5, 0.3])
def test_sneddon_punch_half_space(nu):
    t = np.linspace(0.0, 1.0, 4)
    d = 1e-5 * t
    res = fem_layer.indent("punch", A_PUNCH, t, d, THICK, E0, nu=nu)
    err = np.abs(res.force[1:] / sneddon_force(d[1:], nu) - 1).max()
    assert err < 0.006  # achieved 0.22 % (nu = 0.5), 0.27 % (nu = 0.3)
    assert np.all(res.contact_radius[1:] == A_PUNCH)


def test_hertz_surface_profile():
    t, d = ramp(6)
    res = fem_layer.indent("sphere", R, t, d, THICK, E0, profile_at=[1.0, 0.5])
    (r, w), (r2, w2) = res.profiles
    a = np.sqrt(R * D_MAX)
    inside = r < a
    out = (r > a) & (r < 5 * a)
    ref_in = D_MAX - r[inside] ** 2 / (2 * R)
    x = a / r[out]
    ref_out = D_MAX / np.pi * ((2 - 1 / x**2) * np.arcsin(x) + np.sqrt(1 / x**2 - 1))
    assert np.abs(w[inside] - ref_in).max() < 0.005 * D_MAX  # achieved 0.12 % of d
    assert np.abs(w[out] - ref_out).max() < 0.005 * D_MAX  # achieved 0.09 % of d
    # t = 0.5 s lies between samples 0.4 and 0.6 s: linear interpolation of the profiles
    assert np.isclose(w2[0], 0.5 * D_MAX, rtol=1e-6)  # achieved 9e-12


def test_outer_boundary_condition_does_not_matter():
    """u_r = 0 or traction free at r_out = 10 max(h, 2.5 a): same force (far-field mesh is the
    same graded one at every level, so the coarse level shows it)."""
    t, d = ramp(3)
    f_roller = fem_layer.indent("sphere", R, t, d, THICK, E0, mesh="coarse").force
    f_free = fem_layer.indent("sphere", R, t, d, THICK, E0, mesh="coarse", outer="free").force
    assert np.abs(f_free[1:] / f_roller[1:] - 1).max() < 1e-6  # achieved 2e-10
    h = np.sqrt(R * D_MAX) / 0.5  # chi = 0.5
    f_roller = fem_layer.indent("sphere", R, t, d, h, E0, mesh="coarse").force
    f_free = fem_layer.indent("sphere", R, t, d, h, E0, mesh="coarse", outer="free").force
    assert np.abs(f_free[1:] / f_roller[1:] - 1).max() < 1e-6  # achieved 1.3e-8


# ----------------------------------------------------------------------------- thin layer


def test_dimitriadis_bonded_layer():
    h = 4e-3
    t = np.linspace(0.0, 1.0, 21)
    d = (0.3 * h) ** 2 / R * t**2  # chi = sqrt(R d)/h rises linearly to 0.3
    res = fem_layer.indent("sphere", R, t, d, h, E0, mesh="fine")
    chi = np.sqrt(R * d) / h
    ok = chi > 0.04
    ratio = res.force[ok] / (16 / 9 * E0 * np.sqrt(R) * d[ok] ** 1.5)
    # against the series itself, chi <= 0.3 (the FEM lies above it, growing ~0.25 chi^2)
    dev = ratio / dimitriadis_bonded(chi[ok]) - 1
    assert np.abs(dev).max() < 0.03  # achieved 2.5 % (at chi = 0.3; 0.2 % at chi = 0.1)
    # the exact first-order coefficient -2 alpha0/pi = 1.133 of the thick-layer expansion
    c = np.polyfit(chi[ok], (ratio - 1) / chi[ok], 2)
    assert abs(c[-1] / 1.133 - 1) < 0.02  # achieved 0.43 % (fitted 1.1379)
    # a thinner layer: at chi = 0.5 the series under-predicts the FEM by 8 %; check the trend
    h2 = np.sqrt(R * D_MAX) / 0.5
    t2, d2 = ramp(6)
    res2 = fem_layer.indent("sphere", R, t2, d2, h2, E0, mesh="coarse")
    chi2 = np.sqrt(R * D_MAX) / h2
    ratio2 = res2.force[-1] / (16 / 9 * E0 * np.sqrt(R) * D_MAX**1.5) / dimitriadis_bonded(chi2)
    assert 1.0 < ratio2 < 1.12  # achieved 1.080 (coarse, default and fine alike)


# ----------------------------------------------------------------------------- viscoelastic


def lee_radok(t, t_ramp, nu):
    """Hereditary integral 4 sqrt(R)/(3 (1 - nu^2)) int_0^t E(t - s) d/ds[d(s)^1.5] ds."""

    def one(tt):
        def integrand(s):
            return relax(tt - s) * 1.5 * D_MAX**1.5 / t_ramp * np.sqrt(s / t_ramp)

        return quad(integrand, 0.0, min(tt, t_ramp), limit=200, epsabs=0.0, epsrel=1e-10)[0]

    return 4 * np.sqrt(R) / (3 * (1 - nu**2)) * np.array([one(tt) for tt in t])


@pytest.mark.parametrize(
    "t_ramp, nu, tol",
    [
        (0.05, 0.5, 0.003),  # ramp 10x faster than tau_1 = 0.5 s: achieved 0.036 %
        (1.0, 0.5, 0.003),  # achieved 0.047 %
        (10.0, 0.5, 0.004),  # ramp 2x slower than tau_2 = 5 s: achieved 0.15 %
        (1.0, 0.3, 0.003),  # achieved 0.060 %
    ],
)
def test_lee_radok_ramp_hold(t_ramp, nu, tol):
    t = np.concatenate(
        [np.linspace(0, t_ramp, 31), t_ramp + np.linspace(0, 3 * t_ramp + 5, 21)[1:]]
    )
    d = np.minimum(t / t_ramp, 1.0) * D_MAX
    res = fem_layer.indent("sphere", R, t, d, THICK, E_INF, PRONY, nu=nu)
    ref = lee_radok(t, t_ramp, nu)
    ok = d >= 0.2 * D_MAX
    assert np.abs(res.force[ok] / ref[ok] - 1).max() < tol
    # the hold really relaxes: force drops by more than the FEM error
    assert res.force[-1] < 0.8 * res.force[30]  # achieved 0.35 to 0.60


@pytest.mark.parametrize("nu", [0.5, 0.3])
def test_punch_relaxation_is_elastic_times_hereditary(nu):
    """Fixed contact: F(t) = k_el int E(t - s) d'(s) ds exactly, with k_el the elastic
    stiffness per unit modulus of the same mesh; and k_el is Sneddon's on a thick layer."""
    t_r = 0.2
    t = np.concatenate([np.linspace(0, t_r, 5), np.geomspace(t_r, 20.0, 40)[1:]])
    d = np.minimum(t / t_r, 1.0) * 1e-5
    visco = fem_layer.indent("punch", A_PUNCH, t, d, THICK, E_INF, PRONY, nu=nu)
    elastic = fem_layer.indent("punch", A_PUNCH, t, d, THICK, 1.0, nu=nu)
    k_el = elastic.force[-1] / d[-1]
    rate, tm = 1e-5 / t_r, np.minimum(t, t_r)
    # int_0^t E(t - s) rate ds over the ramp part, in closed form
    her = rate * (
        E_INF * tm + sum(e * tau * (np.exp(-(t - tm) / tau) - np.exp(-t / tau)) for e, tau in PRONY)
    )
    assert np.abs(visco.force[1:] / (k_el * her[1:]) - 1).max() < 1e-8  # achieved 1.6e-11
    assert abs(k_el / sneddon_force(1.0, nu, E=1.0) - 1) < 0.006  # achieved 0.22 % / 0.27 %
    # step-like: after the short ramp the force follows E(t) (long-time ratio E_inf / E(0))
    assert np.isclose(
        visco.force[-1] / visco.force[4], her[-1] / her[4], rtol=1e-8
    )  # achieved 1.1e-11


def test_sphere_unload_elastic_is_reversible_and_releases_contact():
    t = np.linspace(0.0, 2.0, 21)
    d = D_MAX * (1 - np.abs(t - 1.0))
    res = fem_layer.indent("sphere", R, t, d, THICK, E0)
    assert np.allclose(res.force, res.force[::-1], rtol=1e-9, atol=1e-12)  # achieved 0 (identical)
    assert np.allclose(res.contact_radius, res.contact_radius[::-1], rtol=1e-9, atol=0)
    assert res.force[-1] == 0.0 and res.contact_radius[-1] == 0.0
    assert res.contact_radius[15] < 0.8 * res.contact_radius[10]


def test_viscoelastic_unloading_loses_contact_early():
    """A relaxing layer recovers slower than the sphere withdraws: the force reaches zero
    (contact lost) before the depth does, and never pulls."""
    t = np.linspace(0.0, 2.0, 41)
    d = D_MAX * (1 - np.abs(t - 1.0))
    res = fem_layer.indent("sphere", R, t, d, THICK, E_INF, ((5e4, 1.0),))
    assert np.all(res.force >= 0)
    lost = np.nonzero((res.force == 0) & (t > 1.0))[0]
    assert lost.size and t[lost[0]] < 1.8  # achieved 1.55 s


# ----------------------------------------------------------------------------- mesh


def test_mesh_convergence():
    """The 'fine' level changes the force of the 'default' level by less than 0.3 %."""
    t, d = ramp(3)
    h = np.sqrt(R * D_MAX) / 0.5
    f_def = fem_layer.indent("sphere", R, t, d, h, E0, mesh="default").force[1:]
    f_fine = fem_layer.indent("sphere", R, t, d, h, E0, mesh="fine").force[1:]
    assert np.abs(f_def / f_fine - 1).max() < 0.003  # achieved 0.013 % (coarse: 0.023 %)
    tp = np.array([0.0, 1.0])
    dp = np.array([0.0, 1e-5])
    p_def = fem_layer.indent("punch", A_PUNCH, tp, dp, 1e-3, E0, mesh="default").force[1]
    p_fine = fem_layer.indent("punch", A_PUNCH, tp, dp, 1e-3, E0, mesh="fine").force[1]
    assert abs(p_def / p_fine - 1) < 0.003  # achieved 0.066 % (coarse: 0.19 %)


# ----------------------------------------------------------------------------- input checks


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"indenter": "cone"}, "indenter"),
        ({"size": -1.0}, "size"),
        ({"thickness": 0.0}, "thickness"),
        ({"E_inf": -5.0}, "E_inf"),
        ({"nu": 0.6}, "nu"),
        ({"t": np.array([0.1, 0.5, 1.0])}, "start at 0"),
        ({"t": np.array([0.0, 0.5, 0.5])}, "increasing"),
        ({"depth": np.array([0.0, -1e-5, 1e-5])}, ">= 0"),
        ({"depth": np.array([1e-6, 1e-5, 1e-5])}, "depth\\[0\\]"),
        ({"depth": np.array([0.0, 1e-5])}, "shape"),
        ({"prony": [(1e3, -1.0)]}, "tau_j"),
        ({"prony": [1e3]}, "pairs"),
        ({"mesh": "huge"}, "mesh"),
        ({"mesh": -1e-4}, "mesh"),
        ({"profile_at": [3.0]}, "profile_at"),
        ({"outer": "clamped"}, "outer"),
    ],
)
def test_bad_input_raises(kwargs, match):
    args = dict(
        indenter="sphere",
        size=R,
        t=np.array([0.0, 0.5, 1.0]),
        depth=np.array([0.0, 5e-5, 1e-4]),
        thickness=THICK,
        E_inf=E0,
    )
    args.update(kwargs)
    with pytest.raises(ValueError, match=match):
        fem_layer.indent(**args)


def test_an_inclusion_filling_the_layer_scales_the_force_by_its_ratio():
    """The inclusion's modulus factor enters every form consistently: a 'disc' wider and
    deeper than the whole layer is the layer at ratio times the modulus (a linear
    problem): the force scales by the ratio exactly."""
    t = np.linspace(0.0, 0.5, 11)
    d = np.minimum(t / 0.5, 1.0) * 1.5e-3
    plain = fem_layer.indent("sphere", 5e-3, t, d, 0.01, 1e4, [], nu=0.5, mesh="coarse")
    stiff = fem_layer.indent(
        "sphere", 5e-3, t, d, 0.01, 1e4, [], nu=0.5, mesh="coarse", inclusion=(1.0, 0.0, 0.01, 5.0)
    )
    assert stiff.force[1:] == pytest.approx(5.0 * plain.force[1:], rel=1e-9)  # achieved 9e-12
