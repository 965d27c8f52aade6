"""QLV with the fractional-Zener relaxation against the Mittag-Leffler function."""

import math

import numpy as np
import pytest
from scipy.integrate import quad
from scipy.special import erfcx

from tissuesim import fit, protocols
from tissuesim.curves import Curve
from tissuesim.errors import ParameterError
from tissuesim.rheology.qlv_fractional import VALID_WINDOW, FractionalQLV

T = np.geomspace(*VALID_WINDOW, 300)
TAUS = np.geomspace(3e-3, 30.0, 7)  # tau1 [s]: on and between the fixed Prony times


def prony_g(m: FractionalQLV, t):
    g, tau = m.prony_terms()
    return 1 - m.g1 + (g * np.exp(-t[:, None] / tau)).sum(1)


def mittag_leffler_quadrature(alpha, x):
    """E_alpha(-x^alpha) as the Laplace integral of its spectrum (Mainardi 2010, Eq.
    3.59), by adaptive quadrature: E_alpha(-(t/tau)^alpha) at x = t / tau."""
    c, s = math.cos(math.pi * alpha), math.sin(math.pi * alpha)

    def f(v):
        return s / math.pi / (2 * math.cosh(alpha * v) + 2 * c) * math.exp(-x * math.exp(v))

    return quad(f, -60 / alpha, 50, limit=400, epsabs=1e-13)[0]


def test_half_order_relaxes_as_the_closed_form():
    """E_1/2(-sqrt(x)) = erfcx(sqrt(x)) (e^x erfc(sqrt x)): an independent closed form."""
    worst = 0.0
    for tau in TAUS:
        m = FractionalQLV(A=0.02, B=800.0, g1=0.75, alpha=0.5, tau1=tau)
        exact = 1 - m.g1 + m.g1 * erfcx(np.sqrt(T / tau))
        worst = max(worst, np.max(np.abs(prony_g(m, T) - exact)))
    assert worst < 7e-4  # achieved 5.8e-4 (= 0.75 x 7.7e-4, the docstring's bound)


@pytest.mark.parametrize(("alpha", "bound"), [(0.05, 5e-4), (0.3, 3e-4), (0.9, 7e-3)])
def test_the_terms_follow_the_mittag_leffler_function(alpha, bound):
    """Against the spectral integral by adaptive quadrature (another discretisation of the
    same spectrum: the cells' exact masses are not used). Achieved 3.9e-4, 2.3e-4, 5.9e-3."""
    t = np.geomspace(*VALID_WINDOW, 25)
    worst = 0.0
    for tau in TAUS[::2]:
        m = FractionalQLV(A=0.02, B=800.0, g1=1 - 1e-9, alpha=alpha, tau1=tau)
        exact = np.array([mittag_leffler_quadrature(alpha, ti / tau) for ti in t])
        worst = max(worst, np.max(np.abs(prony_g(m, t) - exact)))
    assert worst < bound


def test_the_ends_are_exact():
    """The cells' masses sum to the spectrum's: G(0) = 1 and G(inf) = 1 - g1 exactly."""
    for alpha in (0.05, 0.5, 0.95):
        m = FractionalQLV(A=0.02, B=800.0, g1=0.6, alpha=alpha, tau1=0.1)
        g, tau = m.prony_terms()
        assert g.sum() == pytest.approx(0.6, rel=1e-13) and (g > 0).all()
        assert g.size == 25 and tau[0] == pytest.approx(1e-3) and tau[-1] == pytest.approx(1e5)


def test_a_ramp_hold_is_the_convolution_with_the_closed_form():
    """F(t) = int_0^min(t,T) G(t - s) A B v e^(B v s) ds for a ramp at v to 3 mm held,
    alpha = 1/2 (G by erfcx), by adaptive quadrature: a second code path (no Prony terms,
    no time stepping) against the compiled QLV step at 1 ms."""
    m = FractionalQLV(A=0.02, B=800.0, g1=0.75, alpha=0.5, tau1=0.02)
    h = protocols.ramp_hold(3e-3, 3e-3 / 0.5, 5.0, 1e-3)
    f = m.simulate(h.t, h.x)
    ramp_end = h.t[np.argmax(h.x)]
    v = 3e-3 / ramp_end

    def exact(t):
        def integrand(s):
            return (1 - m.g1 + m.g1 * erfcx(math.sqrt((t - s) / m.tau1))) * (
                m.A * m.B * v * math.exp(m.B * v * s)
            )

        end = min(t, ramp_end)
        return quad(integrand, 0.0, end, points=[end], limit=200, epsabs=1e-12)[0]

    idx = np.searchsorted(h.t, [0.1, 0.3, 0.5, 0.6, 1.0, 2.0, 5.0])
    ref = np.array([exact(h.t[i]) for i in idx])
    # the terms' error where G is steepest, its first 10 ms (the step's error: 1e-5)
    assert np.max(np.abs(f[idx] - ref)) / ref.max() < 2.5e-3  # achieved 1.8e-3


def test_no_relaxing_fraction_is_the_elastic_law():
    m = FractionalQLV(A=0.02, B=800.0, g1=1e-300, alpha=0.4, tau1=0.1)
    h = protocols.ramp_hold(3e-3, 6e-3, 1.0, 1e-3)
    sigma = m.A * np.expm1(m.B * h.x)
    assert np.max(np.abs(m.simulate(h.t, h.x) - sigma)) <= 1e-15 * sigma.max()


def test_the_fraction_and_order_lie_below_one():
    for bad in ({"g1": 1.0}, {"alpha": 1.0}, {"alpha": 0.0}):
        kw = {"A": 0.02, "B": 800.0, "g1": 0.5, "alpha": 0.5, "tau1": 0.1} | bad
        with pytest.raises(ParameterError, match=next(iter(bad))):
            FractionalQLV(**kw)


def test_the_fit_has_bounds_for_every_parameter():
    """The parameter names are the fit's kinds (a force, an exponent, a fraction, an
    order, a time): fit and leave-one-out take the model as it is."""
    m = FractionalQLV(A=0.02, B=800.0, g1=0.75, alpha=0.35, tau1=0.01)
    h = protocols.ramp_hold(3e-3, 3e-3, 2.0, 1e-3)
    curve = fit.prepare(Curve(h.t, h.x, m.simulate(h.t, h.x), "own"), max_dt=0.02)
    space = fit.make_space(FractionalQLV, [curve])
    assert space.names == ("A", "B", "g1", "alpha", "tau1")
    assert (space.lower < space.upper).all()


def test_fitted_to_three_slow_ramps_it_predicts_the_fastest():
    """Issue 25's goal on the power-law set (tests/data/synthetic-multirate/power-law, a
    QLV law with another relaxation function): fitted to the ramps of 1, 10 and 100 s,
    the 0.1 s ramp's prediction, as ``scripts/bench_fit.py`` thins the curves (every
    sample of the ramp and of 2 s of hold, every 50th after; 1 start). Achieved: RMSE
    0.31 %, largest error 1.48 % of peak (goals 1.5 % and 5 %; QLV with 3 Prony terms
    misses the peak by 10 %)."""
    from pathlib import Path

    from tissuesim.curves import read_curve
    from tissuesim.fit.validation import predict

    data = Path(__file__).parent / "data" / "synthetic-multirate" / "power-law"
    curves = []
    for ramp in (0.1, 1.0, 10.0, 100.0):
        c = read_curve(data / f"ramp-hold-{ramp:g}s.csv")
        end, _ = fit.loading_end(c.x, c.t)
        keep = c.t <= c.t[end] + 2.0
        keep[::50] = keep[-1] = True
        curves.append(fit.prepare(Curve(c.t[keep], c.x[keep], c.f[keep], f"{ramp:g} s")))
    model = fit.fit(FractionalQLV, curves[1:], starts=1).model
    fast = curves[0]
    err = predict(model, fast) - fast.f
    assert np.sqrt(np.mean(err**2)) / fast.peak < 0.004
    assert np.max(np.abs(err)) / fast.peak < 0.02
