"""Fung's QLV with the box spectrum against the exponential integral (scipy's exp1)."""

import math

import numpy as np
import pytest
from scipy.special import exp1

from tissuesim import protocols
from tissuesim.cli import main
from tissuesim.curves import read_si_curve
from tissuesim.errors import ParameterError
from tissuesim.rheology import MODELS, FungQLV

T = np.geomspace(1e-4, 1e6, 2000)


def fung_g(C, tau1, tau2, t):
    """Fung's reduced relaxation function, written out here from its definition."""
    return (1 + C * (exp1(t / tau2) - exp1(t / tau1))) / (1 + C * math.log(tau2 / tau1))


def prony_g(m: FungQLV, t):
    p = m.prony()
    return p.g_inf + sum(g * np.exp(-t / tau) for g, tau in zip(p.g, p.tau, strict=True))


@pytest.mark.parametrize(
    ("C", "tau1", "tau2", "bound"),
    [(0.5, 1e-2, 1e2, 5e-4), (2.0, 1e-3, 1e3, 1e-3), (5.0, 1e-3, 1e5, 1.2e-3)],
)  # achieved 4.6e-4, 8.2e-4, 1.14e-3 (the midpoint rule; docstring bound 0.013 D^2)
def test_the_prony_terms_follow_the_box_spectrum(C, tau1, tau2, bound):
    m = FungQLV(A=0.1, B=300.0, C=C, tau1=tau1, tau2=tau2)
    err = np.max(np.abs(prony_g(m, T) - fung_g(C, tau1, tau2, T)))
    assert err < bound
    assert err < 0.013 * (math.log(tau2 / tau1) / 16) ** 2


def test_a_step_relaxes_as_sigma_e_times_g():
    """An ideal step to x0, held: F(t) = sigma_e(x0) G(t) (QLV's definition), through the
    compiled step; the limits G(0) = 1 and G(inf) = 1 / (1 + C L) of the continuous one."""
    m = FungQLV(A=0.1, B=300.0, C=1.0, tau1=0.01, tau2=10.0)
    t = np.concatenate([[0.0], np.geomspace(1e-3, 1e3, 400)])
    x = np.full_like(t, 3e-3)
    f = m.simulate(t, x)
    exact = m.elastic_force_at(3e-3) * fung_g(1.0, 0.01, 10.0, np.maximum(t, 1e-300))
    assert np.max(np.abs(f - exact)) / exact[0] < 6e-4  # achieved 5.0e-4
    assert f[0] == pytest.approx(m.elastic_force_at(3e-3), rel=1e-15)
    long = 1 / (1 + math.log(1000.0))
    assert f[-1] / f[0] == pytest.approx(long, rel=1e-9)  # achieved 1e-13: e^(-1e3/10) ~ 0


def test_the_spectrum_must_have_a_width():
    with pytest.raises(ParameterError, match="tau2"):
        FungQLV(A=0.1, B=300.0, C=1.0, tau1=1.0, tau2=1.0)
    assert MODELS["qlv-fung"] is FungQLV


def test_simulate_takes_every_parameter_of_the_qlv_models(tmp_path):
    """Item 1 of issue 25: A [N], B [1/m], C and g bare, tau [s] on the command line."""
    out = tmp_path / "f.csv"
    args = [
        "simulate",
        "--model",
        "qlv-fung",
        "--param",
        "A=100mN",
        "--param",
        "B=0.3/mm",
        "--param",
        "C=1",
        "--param",
        "tau1=10ms",
        "--param",
        "tau2=10s",
        "--protocol",
        "ramp-hold",
        "--hold",
        "2s",
        "--out",
        str(out),
        "--no-plot",
    ]
    assert main(args) == 0
    curve = read_si_curve(out)
    m = FungQLV(A=0.1, B=300.0, C=1.0, tau1=0.01, tau2=10.0)
    assert np.array_equal(curve.f, m.simulate(curve.t, curve.x))
    prony = [
        "simulate",
        "--model",
        "qlv",
        "--param",
        "A=0.1N",
        "--param",
        "B=300/m",
        "--param",
        "g1=0.3",
        "--param",
        "tau1=1s",
        "--out",
        str(out),
        "--no-plot",
    ]
    assert main(prony) == 0


def test_a_ramp_hold_runs_as_the_prony_qlv():
    m = FungQLV(A=0.1, B=300.0, C=1.0, tau1=0.01, tau2=10.0)
    h = protocols.ramp_hold(3e-3, 3e-3, 2.0, 1e-3)
    both = FungQLV.simulate_batch([m, m.replace(C=2.0)], h.t, h.x)
    assert np.array_equal(both[:, 0], m.prony().simulate(h.t, h.x))
