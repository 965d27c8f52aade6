"""The nonlinear Wiechert element with n branches: n = 2 is the thesis's model."""

import numpy as np
import pytest

from tissuesim import library, protocols
from tissuesim.errors import ParameterError
from tissuesim.rheology import GeneralizedMaxwell, NonlinearWiechertN, closed_form, model_class
from tissuesim.rheology.reference import reference_force
from tissuesim.simulate import simulate

HIST = protocols.ramp_hold(4e-3, 750e-3 / 60, 10.0, 1e-3)


def test_two_branches_are_todays_model_bit_for_bit():
    m2 = library.get("beef-liver-nonlinear").model_params()  # Table 4.4
    mn = NonlinearWiechertN.from_dict(m2.as_dict())
    assert mn.branches == 2 and mn.as_dict() == m2.as_dict()
    assert np.array_equal(simulate(mn, HIST).force, simulate(m2, HIST).force)


def test_linear_springs_are_the_generalized_maxwell_closed_form():
    k, b = (80.0, 40.0, 10.0), (4.0, 40.0, 100.0)
    mn = NonlinearWiechertN(k0=50.0, kappa0=0.0, k=k, b=b, kappa=(0.0,) * 3)
    exact = closed_form.response(GeneralizedMaxwell(k0=50.0, k=k, b=b), HIST)
    f = simulate(mn, HIST).force
    assert np.max(np.abs(f - exact)) / exact.max() < 1e-13  # achieved 7.6e-15 (exact scheme)


def test_three_branches_match_the_reference_integrator():
    mn = NonlinearWiechertN(
        k0=2.0, kappa0=900.0, k=(0.4, 0.1, 0.2), b=(5000.0, 40.0, 2.0), kappa=(1500.0, 80.0, 300.0)
    )
    h = protocols.ramp_hold(4e-3, 750e-3 / 60, 3.0, 1e-3)
    ref = reference_force(mn, h)  # solve_ivp on the virtual points, not the engine
    f = simulate(mn, h).force
    assert np.max(np.abs(f - ref)) / ref.max() < 5e-6  # achieved 5.5e-7 at 1 ms


def test_names_and_validation():
    cls = model_class("nonlinear-wiechert-n")
    assert cls.parameter_names(1) == ("k0", "k1", "b1", "kappa0", "kappa1")
    assert len(cls.parameter_names()) == 11  # three branches by default
    with pytest.raises(ParameterError, match="kappa2"):
        cls.from_dict({"k0": 1, "kappa0": 0, "k1": 1, "k2": 1, "b1": 1, "b2": 1, "kappa1": 0})
    with pytest.raises(ParameterError, match="b1"):
        NonlinearWiechertN(k0=1.0, kappa0=0.0, k=(1.0,), b=(0.0,), kappa=(0.0,))
    m = NonlinearWiechertN(k0=1.0, kappa0=5.0, k=(1.0,), b=(2.0,), kappa=(3.0,)).scaled(2.0)
    assert (m.k0, m.k, m.b, m.kappa) == (2.0, (2.0,), (4.0,), (3.0,))
