"""Linear models: numeric engine = closed form = transfer function; limits; validation."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import signal

from tissuesim.errors import ParameterError
from tissuesim.protocols import cycles, ideal_step, ramp_hold
from tissuesim.rheology import (
    MODELS,
    GeneralizedMaxwell,
    Kelvin,
    KelvinVoigt,
    Maxwell,
    MaxwellKelvin,
    NonlinearWiechert,
    TwoPhaseWiechert,
    Wiechert,
    model_class,
)
from tissuesim.rheology.closed_form import ramp_response, response, step_response
from tissuesim.rheology.reference import reference_force
from tissuesim.simulate import simulate

stiff = st.floats(1.0, 1e3)  # [N/m]
damp = st.floats(0.1, 1e4)  # [N s/m]: time constants from 1e-4 s to 1e4 s

linear_models = st.one_of(
    st.builds(KelvinVoigt, k=stiff, b=damp),
    st.builds(Maxwell, k=stiff, b=damp),
    st.builds(Kelvin, k0=stiff, k1=stiff, b1=damp),
    st.builds(MaxwellKelvin, k0=stiff, k1=stiff, b1=damp, k2=stiff, b2=damp),
    st.builds(Wiechert, k0=stiff, k1=stiff, k2=stiff, b1=damp, b2=damp),
    st.builds(
        GeneralizedMaxwell,
        k0=stiff,
        k=st.lists(stiff, min_size=3, max_size=3).map(tuple),
        b=st.lists(damp, min_size=3, max_size=3).map(tuple),
    ),
)

DT = 1e-3
STEP = ideal_step(depth=4e-3, hold=2.0, dt=DT)
RAMP = ramp_hold(depth=2.5e-3, rate=12.5e-3, hold=1.8, dt=DT)  # 0.2 s ramp, knots on the grid


def _rel(a, b):
    return np.max(np.abs(a - b)) / np.max(np.abs(b))


@settings(max_examples=60, deadline=None)
@given(model=linear_models, step=st.booleans())
def test_numeric_equals_closed_form_and_transfer_function(model, step):
    history = STEP if step else RAMP
    numeric = simulate(model, history).force
    closed = response(model, history)
    # both exact for piecewise-linear input: round-off only (achieved 2.8e-14; bound 36x)
    assert _rel(numeric, closed) < 1e-12
    if isinstance(model, KelvinVoigt):
        return  # b s + k is improper: scipy.signal cannot simulate it (checked below)
    num, den = model.transfer_function()
    _, y, _ = signal.lsim((num, den), U=history.x, T=history.t, interp=True)
    assert _rel(numeric, y) < 1e-12  # lsim's first-order hold is exact too (achieved 3.3e-14)


FAMILIES = [
    KelvinVoigt(k=200.0, b=30.0),
    Maxwell(k=100.0, b=20.0),
    Kelvin(k0=50.0, k1=100.0, b1=30.0),
    MaxwellKelvin(k0=50.0, k1=100.0, b1=30.0, k2=80.0, b2=200.0),
    Wiechert(k0=906.0, k1=962.0, k2=771.0, b1=42.81, b2=213.93),
    GeneralizedMaxwell(k0=20.0, k=(300.0, 150.0, 60.0), b=(3.0, 30.0, 300.0)),
    TwoPhaseWiechert(k0=8.25, k1=90.88, k2=3.49, b1=800.9, b2=0.093, kappa0=601.1, delta=1.8e-3),
    NonlinearWiechert(  # Table 4.4, nonlinear
        k0=2.03, k1=0.438, k2=0.102, b1=5073.0, b2=39.24, kappa0=909.9, kappa1=1522.0, kappa2=81.18
    ),
]
CYCLES = cycles(3e-3, 10e-3, 2, DT, hold=0.2)  # loading, hold, unloading, rest, twice


@pytest.mark.parametrize("history", [STEP, CYCLES], ids=["step", "cycles"])
@pytest.mark.parametrize("model", FAMILIES, ids=lambda m: m.name)
def test_engine_equals_each_models_own_equations(model, history):
    """The reference integrates each family's equations from its named parameters
    (never through the engine's network mapping), so a wrong mapping fails here."""
    f = simulate(model, history).force
    ref = reference_force(model, history)
    if model.is_linear:
        # the engine is exact: the reference's rtol 1e-10 (achieved <= 3.6e-11; bound 8x)
        assert _rel(f, ref) < 3e-10
    else:
        # second-order scheme at 1 ms (achieved 1.3e-9 step, 2.4e-7 cycles;
        # two-phase 2.3e-12, its nonlinear spring has no state); bound 10x
        assert _rel(f, ref) < 3e-6


def test_kelvin_voigt_ramp_is_k_v_t_plus_b_v():
    m = KelvinVoigt(k=200.0, b=30.0)
    f = simulate(m, RAMP).force
    t = RAMP.t
    on_ramp = (t > 0) & (t <= 0.2)
    v = 12.5e-3
    assert np.allclose(f[on_ramp], m.k * v * t[on_ramp] + m.b * v, rtol=1e-13, atol=0)  # 1.3e-14
    assert np.allclose(m.transfer_function()[0], [m.b, m.k])


def test_closed_forms_match_thesis_equations():
    """Eq. 4.8 (step) and Eq. 4.11 (ramp) for the linear Wiechert model."""
    m = Wiechert(k0=906.0, k1=962.0, k2=771.0, b1=4281.0, b2=21393.0)  # Table 4.1
    t = np.linspace(0.01, 100.0, 50)
    y0, v = 7e-3, 1e-3
    eq48 = y0 * (m.k0 + m.k1 * np.exp(-m.k1 * t / m.b1) + m.k2 * np.exp(-m.k2 * t / m.b2))
    eq411 = v * (
        m.k0 * t + m.b1 * (1 - np.exp(-m.k1 * t / m.b1)) + m.b2 * (1 - np.exp(-m.k2 * t / m.b2))
    )
    # round-off (achieved 2.2e-16 and 7.5e-15; bound 13x the larger)
    assert np.allclose(step_response(m, t, y0), eq48, rtol=1e-13, atol=0)
    assert np.allclose(ramp_response(m, t, v), eq411, rtol=1e-13, atol=0)


def test_wiechert_transfer_function_is_eq_1_11_and_the_general_n_branch_form():
    w = Wiechert(k0=4.86, k1=57.81, k2=53.32, b1=9987.0, b2=10464.0)
    g = GeneralizedMaxwell(k0=w.k0, k=(w.k1, w.k2), b=(w.b1, w.b2))
    (nw, dw), (ng, dg) = w.transfer_function(), g.transfer_function()
    assert np.allclose(nw / dw[0], ng / dg[0], rtol=1e-14, atol=0)  # achieved 1.2e-16
    assert np.allclose(dw / dw[0], dg / dg[0], rtol=1e-14, atol=0)  # achieved 0


@pytest.mark.parametrize(
    "model",
    [
        MaxwellKelvin(k0=50.0, k1=100.0, b1=30.0, k2=80.0, b2=200.0),
        MaxwellKelvin(k0=1.0, k1=500.0, b1=0.5, k2=3.0, b2=5000.0),
    ],
)
def test_maxwell_kelvin_equivalent_spectrum_matches_its_five_element_network(model):
    """The Prony conversion vs a direct solve_ivp of the series network."""
    f = simulate(model, RAMP).force
    ref = reference_force(model, RAMP)
    assert _rel(f, ref) < 2e-10  # reference rtol 1e-10 (achieved 7.1e-12 and 2.1e-11)
    # no residual force: zero static gain F(0)/U(0), and the hold relaxes monotonically
    num, den = model.transfer_function()
    assert num[-1] == 0.0 and den[-1] > 0.0
    assert np.all(np.diff(f[RAMP.t > 0.2]) < 0)


@settings(max_examples=25, deadline=None)
@given(k0=stiff, k1=stiff, k2=stiff, b1=damp, b2=damp)
def test_nonlinear_with_zero_kappa_is_linear_wiechert(k0, k1, k2, b1, b2):
    lin = Wiechert(k0=k0, k1=k1, k2=k2, b1=b1, b2=b2)
    nl = NonlinearWiechert(k0=k0, k1=k1, k2=k2, b1=b1, b2=b2, kappa0=0.0, kappa1=0.0, kappa2=0.0)
    tp = TwoPhaseWiechert(k0=k0, k1=k1, k2=k2, b1=b1, b2=b2, kappa0=0.0, delta=0.0)
    f_lin = simulate(lin, RAMP).force
    # the same arithmetic with kappa = 0 (achieved 1.1e-16; bound: 10 ulp)
    assert _rel(simulate(nl, RAMP).force, f_lin) < 1e-15
    assert _rel(simulate(tp, RAMP).force, f_lin) < 1e-15


def test_tiny_kappa_approaches_linear():
    """The nonlinear code path (kappa != 0) tends to the linear model as kappa -> 0."""
    base = dict(k0=2.0, k1=50.0, k2=20.0, b1=30.0, b2=3.0)
    lin = simulate(Wiechert(**base), RAMP).force
    errs = [
        _rel(simulate(NonlinearWiechert(**base, kappa0=e, kappa1=e, kappa2=e), RAMP).force, lin)
        for e in (1e-2, 1e-3)
    ]
    # first order in kappa: the difference is kappa x 1.696e-3 m (achieved ratio 0.1000000)
    assert errs[1] / errs[0] == pytest.approx(0.1, rel=1e-3)
    assert errs[0] == pytest.approx(1.696e-5, rel=1e-3)  # achieved 1.6960e-5


def test_two_phase_branches_wait_for_delta():
    m = TwoPhaseWiechert(k0=8.25, k1=90.88, k2=3.49, b1=800.9, b2=0.093, kappa0=601.1, delta=1.8e-3)
    h = ramp_hold(4e-3, 750e-3 / 60, 5.0, DT)
    f = simulate(m, h).force
    below = h.x < 1.8e-3
    spring_only = m.k0 * h.x * np.exp(m.kappa0 * h.x)
    assert np.allclose(f[below], spring_only[below], rtol=1e-14, atol=0)  # achieved 2.2e-16
    # continuous at delta: the largest 1 ms increment is the ramp's own (achieved 5.0 mN),
    # where the literal reading of Eq. 4.13 jumps by k1 delta = 164 mN
    assert np.all(np.abs(np.diff(f[h.t <= 0.32])) < 0.01)
    assert _rel(f, reference_force(m, h)) < 2e-11  # achieved 2.0e-12; bound 10x


@pytest.mark.parametrize(
    ("cls", "values", "field"),
    [
        (NonlinearWiechert, dict(k0=-1.0), "k0"),
        (NonlinearWiechert, dict(b2=float("nan")), "b2"),
        (NonlinearWiechert, dict(kappa1=-3.0), "kappa1"),
        (TwoPhaseWiechert, dict(delta=-1e-3), "delta"),
        (Wiechert, dict(b1=0.0), "b1"),
        (Kelvin, dict(k1=float("inf")), "k1"),
    ],
)
def test_bad_parameters_raise_a_typed_error_naming_the_field(cls, values, field):
    good = {
        "k0": 1.0,
        "k1": 1.0,
        "k2": 1.0,
        "b1": 1.0,
        "b2": 1.0,
        "kappa0": 1.0,
        "kappa1": 1.0,
        "kappa2": 1.0,
        "delta": 1e-3,
    }
    params = {n: good[n] for n in cls.field_names()} | values
    with pytest.raises(ParameterError, match=field) as info:
        cls(**params)
    assert info.value.field == field


def test_from_dict_names_missing_and_unknown_fields():
    with pytest.raises(ParameterError, match="'b2': missing"):
        Wiechert.from_dict({"k0": 1, "k1": 1, "k2": 1, "b1": 1})
    with pytest.raises(ParameterError, match="'k9': not a parameter"):
        Wiechert.from_dict({"k0": 1, "k1": 1, "k2": 1, "b1": 1, "b2": 1, "k9": 1})
    with pytest.raises(ParameterError, match="unknown model"):
        model_class("burgers")
    g = GeneralizedMaxwell.from_dict({"k0": 1, "k1": 2, "b1": 3, "k2": 4, "b2": 5})
    assert g.k == (2.0, 4.0) and g.b == (3.0, 5.0)


def test_area_scaling_scales_forces_not_exponents():
    m = NonlinearWiechert(
        k0=2.03, k1=0.438, k2=0.102, b1=5073, b2=39.24, kappa0=909.9, kappa1=1522, kappa2=81.18
    )
    s = m.scaled(1 / 4e-4)  # Eq. 4.10: specific values
    assert s.k0 == pytest.approx(5075.0, rel=1e-15) and s.kappa1 == m.kappa1
    f, fs = simulate(m, RAMP).force, simulate(s, RAMP).force
    assert np.allclose(fs * 4e-4, f, rtol=1e-14, atol=0)  # achieved 2.8e-16


def test_every_model_is_registered():
    assert set(MODELS) == {
        "kelvin-voigt",
        "maxwell",
        "kelvin",
        "maxwell-kelvin",
        "wiechert",
        "generalized-maxwell",
        "two-phase",
        "nonlinear-wiechert",
        "nonlinear-wiechert-n",
        "qlv",
        "fractional-wiechert",
        "nonlinear-fractional-wiechert",
        "qlv-fung",
        "qlv-fractional",
        "qlv-spectrum",
        "nonlinear-wiechert-spectrum",
    }
