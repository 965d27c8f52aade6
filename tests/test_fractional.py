"""Spring-pot (fractional) Wiechert elements against the exact power law."""

import math

import numpy as np
import pytest

from tissuesim import protocols
from tissuesim.errors import ParameterError
from tissuesim.fit.space import fit_order
from tissuesim.rheology import (
    MODELS,
    FractionalWiechert,
    NonlinearFractionalWiechert,
    NonlinearWiechertN,
    fractional,
)
from tissuesim.rheology.fractional import VALID_WINDOW, springpot_prony, springpot_relaxation
from tissuesim.rheology.reference import reference_force
from tissuesim.simulate import simulate

T_WINDOW = np.geomspace(*VALID_WINDOW, 500)
ALPHAS = np.linspace(0.05, 0.95, 19)


def _prony_sum(k, tau, t, b0=None):
    if b0 is not None:  # integral of G from 0 to t (the damper's impulse included): the
        # force per unit rate of a ramp
        return (k[:, None] * tau[:, None] * -np.expm1(-t / tau[:, None])).sum(0) + b0
    return (k[:, None] * np.exp(-t / tau[:, None])).sum(0)


def test_the_branches_relax_as_the_power_law_over_the_window():
    """sum k_j e^(-t/tau_j) against c t^-alpha / Gamma(1 - alpha), alpha 0.05-0.95."""
    worst = 0.0
    for alpha in ALPHAS:
        k, tau, _ = springpot_prony(2.5, alpha)
        exact = springpot_relaxation(2.5, alpha, T_WINDOW)
        worst = max(worst, np.max(np.abs(_prony_sum(k, tau, T_WINDOW) / exact - 1)))
    assert worst < 0.011  # achieved 1.053e-2 (the docstring's 1.1 %; 1.02e-2 with 15 branches)


def test_the_branches_integrate_to_the_exact_ramp_response():
    """Integral of G: c t^(1 - alpha) / Gamma(2 - alpha), the force per unit ramp rate."""
    worst = 0.0
    for alpha in ALPHAS:
        k, tau, b0 = springpot_prony(2.5, alpha)
        exact = 2.5 * T_WINDOW ** (1 - alpha) / math.gamma(2 - alpha)
        worst = max(worst, np.max(np.abs(_prony_sum(k, tau, T_WINDOW, b0) / exact - 1)))
    assert worst < 0.0008  # achieved 7.1e-4 (the docstring's 0.08 %; 4.9e-3 with 15 branches)


def test_the_weights_follow_c_and_alpha_on_fixed_times():
    k1, tau1, b1 = springpot_prony(1.0, 0.3)
    k2, tau2, _ = springpot_prony(7.0, 0.6)
    assert np.array_equal(tau1[2:], tau2[2:])  # the trapezoid nodes do not move
    assert np.allclose(tau1[2:], np.geomspace(100.0, 1e-3, 9), rtol=1e-14)
    k7, _, b7 = springpot_prony(7.0, 0.3)
    assert np.allclose(k7, 7.0 * k1, rtol=1e-15) and b7 == pytest.approx(7.0 * b1, rel=1e-15)
    assert k1.size == 11 and len(NonlinearFractionalWiechert.parameter_names()) == 5


def test_the_refinement_keeps_every_weight_positive_and_near_the_closed_rule():
    """Over the whole order range (the fit may go there): the refined stiffnesses and the
    damper are positive and within 10 % of the closed-form rule's (achieved -6.1 % to
    +7.8 %); the slow tail's two Gauss-Jacobi nodes integrate cubics exactly."""
    for alpha in np.concatenate([[1e-3, 0.01], np.linspace(0.02, 0.98, 49), [0.999]]):
        k, tau, b0 = springpot_prony(1.0, alpha)
        k_rule, tau_rule, b0_rule = fractional._rule(alpha)
        assert np.array_equal(tau, tau_rule) and np.all(k > 0) and b0 > 0
        change = np.append(k / k_rule, b0 / b0_rule) - 1
        assert np.max(np.abs(change)) < 0.1
        y, w = fractional._gauss_jacobi_2(alpha)
        for m in range(4):
            assert w @ y**m == pytest.approx(1 / (alpha + m), rel=1e-12)


@pytest.mark.parametrize(  # achieved 2.8e-4, 7.7e-4, 6.2e-4 (15 branches: 5.1e-4, 3.9e-3, 1.5e-2)
    ("alpha", "bound"), [(0.1, 4e-4), (0.5, 1e-3), (0.9, 1e-3)]
)
@pytest.mark.parametrize("ramp_s", [0.1, 1.0, 10.0])
def test_the_engine_matches_the_exact_ramp_hold_of_spring_and_springpot(alpha, bound, ramp_s):
    """F = k0 x + c v / Gamma(2 - alpha) (t^(1-alpha) - (t - T)_+^(1-alpha)) for a ramp of
    duration T at rate v, held 30 s (after the window's 10 ms start), in % of peak."""
    m = FractionalWiechert(k0=20.0, c=100.0, alpha=alpha)
    h = protocols.ramp_hold(3e-3, 3e-3 / ramp_s, 30.0, 1e-3)
    t, ramp_end = h.t, h.t[np.argmax(h.x)]
    v = 3e-3 / ramp_end
    after = np.clip(t - ramp_end, 0.0, None) ** (1 - alpha)
    exact = m.k0 * h.x + m.c * v / math.gamma(2 - alpha) * (t ** (1 - alpha) - after)
    err = np.abs(simulate(m, h).force - exact)[t >= VALID_WINDOW[0]]
    assert err.max() / exact.max() < bound


def test_linear_exponents_are_the_linear_model_bit_for_bit():
    lin = FractionalWiechert(k0=20.0, c=100.0, alpha=0.4)
    non = NonlinearFractionalWiechert(k0=20.0, kappa0=0.0, c=100.0, alpha=0.4, kappa=0.0)
    h = protocols.ramp_hold(3e-3, 6e-3, 5.0, 1e-3)
    assert np.array_equal(simulate(lin, h).force, simulate(non, h).force)


def test_the_nonlinear_element_matches_the_reference_integrator():
    """The same 11 branches integrated by Radau (reference.py), independent of the engine,
    plus the damper's force ``b0 v`` (the reference's rate: that of the segment ending at
    each sample, 0 at the first, as the engine's; without it 8.3e-4)."""
    m = NonlinearFractionalWiechert(k0=20.0, kappa0=300.0, c=100.0, alpha=0.3, kappa=500.0)
    net = m.network()
    same = NonlinearWiechertN(
        k0=m.k0,
        kappa0=m.kappa0,
        k=tuple(net.k[:, 0]),
        b=tuple(net.b[:, 0]),
        kappa=tuple(net.kappa[:, 0]),
    )
    h = protocols.ramp_hold(3e-3, 6e-3, 10.0, 1e-3)
    rate = np.concatenate([[0.0], np.diff(h.x) / np.diff(h.t)])
    ref = reference_force(same, h) + net.b0[0] * rate
    assert np.max(np.abs(simulate(m, h).force - ref)) / ref.max() < 1e-5  # achieved 1.2e-6


def test_the_order_must_lie_between_a_spring_and_a_damper():
    for alpha in (0.0, 1.0, 1.5):
        with pytest.raises(ParameterError, match="alpha"):
            FractionalWiechert(k0=1.0, c=1.0, alpha=alpha)


def test_area_scaling_scales_the_springpot_coefficient():
    m = NonlinearFractionalWiechert(k0=2.0, kappa0=3.0, c=5.0, alpha=0.3, kappa=7.0)
    s = m.scaled(4e-4)
    assert (s.k0, s.c, s.alpha, s.kappa) == (2.0 * 4e-4, 5.0 * 4e-4, 0.3, 7.0)


def test_registered_so_fit_simulate_and_palpate_see_them():
    for cls in (FractionalWiechert, NonlinearFractionalWiechert):
        assert MODELS[cls.name] is cls and cls.name in fit_order()


def test_a_step_loads_the_equilibrium_and_branch_springs_at_their_own_exponents():
    """At the instant of a step to x, no damper has moved: F = k0 x e^(kappa0 x) +
    sum_j k_j x e^(kappa x) (Eq. 4.9's springs; kappa0 and kappa differ here)."""
    m = NonlinearFractionalWiechert(k0=20.0, kappa0=300.0, c=100.0, alpha=0.3, kappa=900.0)
    x = 3e-3
    h = protocols.History.from_knots(np.array([0.0, 1.0]), np.array([x, x]), 1e-3)
    k, _, _ = springpot_prony(m.c, m.alpha)
    exact = m.k0 * x * math.exp(m.kappa0 * x) + k.sum() * x * math.exp(m.kappa * x)
    assert simulate(m, h).force[0] == pytest.approx(exact, rel=1e-12)  # achieved 1e-16
