"""The vectorised engine: accuracy, order, stability, tangents, passivity."""

from decimal import Decimal, getcontext

import numpy as np
import pytest

from tissuesim.errors import ModelValidityError
from tissuesim.protocols import cycles, ideal_step, ramp_hold
from tissuesim.rheology import (
    Elements,
    Kelvin,
    KelvinVoigt,
    Maxwell,
    MaxwellKelvin,
    Network,
    NonlinearWiechert,
    TwoPhaseWiechert,
    Wiechert,
    kernel,
)
from tissuesim.rheology.kernel import spring_energy
from tissuesim.rheology.reference import reference_force
from tissuesim.simulate import simulate, simulate_batch

LIVER = NonlinearWiechert(  # Table 4.4, nonlinear
    k0=2.03, k1=0.438, k2=0.102, b1=5073.0, b2=39.24, kappa0=909.9, kappa1=1522.0, kappa2=81.18
)
SAMPLE_12 = NonlinearWiechert(  # Table 6.3, sample 12: the stiffest published branches
    k0=18.79, k1=5.65, k2=0.17, b1=0.29, b2=0.07, kappa0=226.61, kappa1=355.52, kappa2=431.72
)
SAMPLE_8 = NonlinearWiechert(  # Table 6.3, sample 8
    k0=63.95, k1=0.48, k2=3.44e-5, b1=0.61, b2=9.07, kappa0=9.94, kappa1=990.62, kappa2=59.83
)


@pytest.mark.parametrize(
    ("model", "achieved"), [(LIVER, 6.9e-7), (SAMPLE_12, 1.7e-7), (SAMPLE_8, 2.4e-7)]
)
def test_nonlinear_matches_solve_ivp_at_1ms(model, achieved):
    """Against Eqs. 4.14-4.16 written out from the named parameters (the reference
    never uses the engine's network mapping): a swapped kappa1/kappa2 fails here."""
    h = ramp_hold(4e-3, 750e-3 / 60, 3.0, 1e-3)
    f = simulate(model, h).force
    ref = reference_force(model, h)
    # second-order discretisation error at 1 ms, relative to peak; bound 10x achieved
    assert np.max(np.abs(f - ref)) / np.max(np.abs(ref)) < 10 * achieved


def test_convergence_order_is_two():
    """Documented in elements.py: exponential Rosenbrock-Euler, second order."""
    model = SAMPLE_8
    coarse = 8e-3
    h_ref = ramp_hold(4e-3, 12.5e-3, 1.0, coarse)  # knots on every grid below
    ref = reference_force(model, h_ref, rtol=1e-12, atol=1e-16)
    errors = []
    for dt in (coarse, coarse / 2, coarse / 4, coarse / 8):
        h = ramp_hold(4e-3, 12.5e-3, 1.0, dt)
        f = simulate(model, h).force
        on_ref = np.isin(np.round(h.t / coarse, 9), np.round(h_ref.t / coarse, 9))
        errors.append(np.max(np.abs(f[on_ref] - ref)))
    orders = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    # achieved 2.0042, 2.0013, 2.0006 (a first-order scheme gives ~1); bound +-0.05
    assert np.all(np.abs(orders - 2.0) < 0.05), orders
    assert errors[0] < 4.3e-5  # [N] at 8 ms, peak 0.27 N (achieved 4.27e-6; bound 10x)


def test_stiff_branch_relaxes_without_oscillation_at_1ms():
    """lam*dt >> 1: the step is a Newton step onto equilibrium; no ringing."""
    stiff = NonlinearWiechert(
        k0=10.0, k1=500.0, k2=200.0, b1=1e-3, b2=1e-4, kappa0=200.0, kappa1=800.0, kappa2=500.0
    )
    h = ideal_step(4e-3, 0.5, 1e-3)
    f = simulate(stiff, h).force
    assert np.all(np.diff(f) <= 0.0)  # monotone relaxation (achieved: largest increment 0)
    equilibrium = stiff.k0 * 4e-3 * np.exp(stiff.kappa0 * 4e-3)
    assert f[1] > 100 * equilibrium  # the branches do carry the step first (achieved 219x)
    assert f[-1] == pytest.approx(equilibrium, rel=1e-14)  # achieved exact


def test_sample_12_hold_is_monotone():
    f = simulate(SAMPLE_12, ramp_hold(4e-3, 50e-3, 30.0, 1e-3)).force
    hold = f[81:]
    assert np.all(np.diff(hold) <= 0)  # achieved: largest increment 0 (equilibrium reached)


@pytest.mark.parametrize(
    "model",
    [
        LIVER,
        SAMPLE_12,
        Wiechert(k0=4.86, k1=57.81, k2=53.32, b1=9987, b2=10464),
        TwoPhaseWiechert(
            k0=8.25, k1=90.88, k2=3.49, b1=800.9, b2=0.093, kappa0=601.1, delta=1.8e-3
        ),
        KelvinVoigt(k=100.0, b=3.0),
    ],
)
def test_tangent_stiffness_equals_finite_difference(model):
    h = ramp_hold(3e-3, 10e-3, 0.2, 1e-3)
    n = h.t.size - 1
    eps = 1e-8
    out = {}
    for sign in (-1, 0, 1):
        e = Elements(model.network())
        for i in range(n):
            e.step(h.x[i], h.t[i] - h.t[i - 1] if i else 0.0)
        e.step(h.x[n] + sign * eps, h.t[n] - h.t[n - 1])
        out[sign] = (e.force[0], e.tangent_stiffness()[0], e.instantaneous_stiffness()[0])
    fd = (out[1][0] - out[-1][0]) / (2 * eps)
    # central difference: truncation (eps kappa)^2 and round-off; achieved <= 4.7e-11
    assert out[0][1] == pytest.approx(fd, rel=5e-10)
    # instantaneous: dampers frozen, i.e. a jump (dt = 0) from the same state
    jumped = {}
    for sign in (-1, 0, 1):
        e = Elements(model.network())
        for i in range(n + 1):
            e.step(h.x[i], h.t[i] - h.t[i - 1] if i else 0.0)
        if sign:
            e.step(h.x[n] + sign * eps, 0.0)
        jumped[sign] = (e.force[0], e.instantaneous_stiffness()[0])
    fd0 = (jumped[1][0] - jumped[-1][0]) / (2 * eps)
    assert jumped[0][1] == pytest.approx(fd0, rel=5e-10)  # achieved <= 5.1e-11


# The balance is closed by trapezoidal quadrature at dt = 0.2 ms: second order for
# smooth forces (achieved |rel| <= 3.9e-7: bound 4e-6), first order where the force
# has a kink or a jump (Kelvin-Voigt's b v at each reversal: 1.6e-4; the two-phase
# engagement at delta: 7.9e-5; bound ~10x).
@pytest.mark.parametrize(
    ("model", "rel"),
    [
        (KelvinVoigt(k=100.0, b=3.0), 2e-3),
        (Maxwell(k=100.0, b=20.0), 4e-6),
        (Kelvin(k0=50.0, k1=100.0, b1=30.0), 4e-6),
        (MaxwellKelvin(k0=50.0, k1=100.0, b1=30.0, k2=80.0, b2=200.0), 4e-6),
        (Wiechert(k0=4.86, k1=57.81, k2=53.32, b1=99.87, b2=10.464), 4e-6),
        (LIVER, 4e-6),
        (SAMPLE_12, 4e-6),
        (
            TwoPhaseWiechert(
                k0=8.25, k1=90.88, k2=3.49, b1=80.09, b2=0.093, kappa0=601.1, delta=1.8e-3
            ),
            1e-3,
        ),
    ],
)
def test_passivity_over_loading_unloading_cycles(model, rel):
    """Work in = energy stored at the end + energy dissipated by the dampers, and >= 0."""
    h = cycles(4e-3, 5e-3, 2, 2e-4, hold=0.3)
    e = Elements(model.network())
    n = h.t.size
    force, power = np.empty(n), np.empty(n)
    for i in range(n):
        e.step(h.x[i], h.t[i] - h.t[i - 1] if i else 0.0)
        force[i], power[i] = e.force[0], e.dissipation_power()[0]
    dx, dt = np.diff(h.x), np.diff(h.t)
    work = np.sum(0.5 * (force[1:] + force[:-1]) * dx)
    if isinstance(model, KelvinVoigt):  # damper power is constant over each step
        dissipated = np.sum(power[1:] * dt)
    else:
        dissipated = np.sum(0.5 * (power[1:] + power[:-1]) * dt)
    stored = e.stored_energy()[0]
    assert work >= 0 and dissipated >= 0
    assert work - stored == pytest.approx(dissipated, rel=rel)


def test_overflow_is_a_validity_error():
    absurd = LIVER.replace(kappa0=1e6)
    with pytest.raises(ModelValidityError, match="outside the model's validity"):
        simulate(absurd, ramp_hold(4e-3, 1e-2, 0.1, 1e-3))


def test_batch_of_different_sets_equals_one_by_one():
    models = [LIVER, SAMPLE_12, SAMPLE_8]
    h = ramp_hold(4e-3, 750e-3 / 60, 1.0, 1e-3)
    batch = simulate_batch(
        Network.concat([m.network() for m in models]), h.t, np.tile(h.x[:, None], 3)
    )
    for j, m in enumerate(models):
        assert np.array_equal(batch[:, j], simulate(m, h).force)


def test_history_kernel_equals_stepping_elements():
    """simulate's compiled history loop and the per-step path (MuJoCo's) agree exactly."""
    h = cycles(4e-3, 100e-3 / 60, 2, 2e-3, hold=0.5)
    f = simulate(LIVER, h).force
    e = Elements(LIVER.network())
    stepped = [e.step(x, dt)[0] for x, dt in zip(h.x, np.diff(h.t, prepend=h.t[0]), strict=True)]
    assert np.array_equal(f, np.array(stepped))


def test_a_uniform_network_is_one_parameter_set_and_a_mixed_one_keeps_each_element_own():
    """The kernel stores a uniform network's parameters once and a mixed one's per element:
    a mixed batch equals every element simulated alone, bit for bit."""
    assert Elements(LIVER.network().tile(5)).pe.shape[1] == 1
    factors = (1.0, 2.0, 1.0, 0.5, 2.0, 1.0)
    net = Network.concat([LIVER.network().scaled(f) for f in factors])
    e = Elements(net)
    assert e.pe.shape[1] == len(factors) and np.array_equal(e.pid, np.arange(len(factors)))
    h = ramp_hold(4e-3, 750e-3 / 60, 0.5, 1e-3)
    depths = h.x[:, None] * np.linspace(0.7, 1.0, len(factors))
    batch = simulate_batch(net, h.t, depths)
    for j, f in enumerate(factors):
        alone = simulate_batch(LIVER.network().scaled(f), h.t, depths[:, j])[:, 0]
        assert np.array_equal(batch[:, j], alone)


def test_homogeneous_grid_equals_single_element():
    """Area-scaled copies of one element give the scaled single-element force."""
    h = ramp_hold(4e-3, 100e-3 / 60, 1.0, 1e-3)
    net = LIVER.network().scaled(1e-6).tile(64)
    f = simulate_batch(net, h.t, np.tile(h.x[:, None], 64))
    single = simulate(LIVER, h).force * 1e-6
    assert np.allclose(f, single[:, None], rtol=1e-14, atol=0)  # achieved 4.3e-16


def _decimal(x: float) -> Decimal:
    return Decimal(x)  # exact: every float is a finite binary fraction


@pytest.mark.parametrize("z", [-5.0, -0.5, -0.0201, -0.0199, -1e-3, -1e-9, 1e-9, 0.0199, 0.0201])
def test_phi1_is_exact_on_both_sides_of_its_series(z):
    """phi1(z) = (e^z - 1) / z, the step's factor for every branch: the kernel takes its
    Taylor series below |z| = 0.02 and expm1 above. Against 40-digit decimal arithmetic:
    within 2 ulp on both sides (achieved <= 2.2e-16 relative, 1 ulp)."""
    getcontext().prec = 40
    exact = float((_decimal(z).exp() - 1) / _decimal(z))
    assert kernel.phi1_scalar(z) == pytest.approx(exact, rel=4.5e-16, abs=0)


@pytest.mark.parametrize(
    "a", [-0.5, -1.01e-4, -9.9e-5, -1e-6, 1e-6, 5e-5, 9.9e-5, 1.01e-4, 0.5, 3.0]
)
def test_stored_energy_is_the_integral_of_the_spring_force(a):
    """E(d) = int_0^d k s e^{kappa s} ds = k (e^{kappa d} (kappa d - 1) + 1) / kappa^2 (the
    progressive spring, Eqs. 4.14-4.16), evaluated in 40-digit decimal arithmetic, against
    the kernel: its series for |a| = |kappa d| < 1e-4 (truncated after a^2: relative
    error a^3 / 15, achieved 6.5e-14 at 9.9e-5; bound 3x) and the closed form above, which
    cancels as a -> 0 (relative rounding about 3e-16 / a^2: achieved 3.2e-8 at -1.01e-4;
    bound 1e-15 / a^2, 3x there)."""
    getcontext().prec = 40
    k, kappa = 2.0, 900.0
    d = a / kappa
    ka = _decimal(kappa) * _decimal(d)
    exact = float(_decimal(k) * (ka.exp() * (ka - 1) + 1) / (_decimal(kappa) ** 2))
    bound = (abs(a) ** 3 / 5 if abs(a) < 1e-4 else 1e-15 / a**2) + 1e-15
    assert spring_energy(k, kappa, d) == pytest.approx(exact, rel=bound, abs=0)
