"""The exact Jacobian (the kernel's forward sensitivities) against finite differences."""

import numpy as np
import pytest

from tissuesim import fit, library, protocols
from tissuesim.fit.objective import Objective
from tissuesim.rheology import Kelvin, TwoPhaseWiechert, kernel, model_class
from tissuesim.rheology.elements import kernel_params
from tissuesim.synthetic import sampled_curve

TRUTH = library.get("beef-liver-nonlinear").model_params()  # Table 4.4, nonlinear
RELAX = protocols.ramp_hold(4e-3, 750e-3 / 60, 20.0, 1e-3)
SLOW = protocols.ramp(3.6e-3, 20e-3 / 60, 1e-3)


def curves(model, noise=1e-3, seed=4):
    rng = np.random.default_rng(seed)
    return [fit.prepare(sampled_curve(model, h, 62.5, noise, rng)) for h in (RELAX, SLOW)]


def central(obj: Objective, theta: np.ndarray, step: float = 1e-4) -> np.ndarray:
    """Central differences of the weighted residuals, in one batch of 2 p sets (the step
    balances truncation, ~step^2, against rounding, ~1/step: 1e-4 agrees best)."""
    e = np.eye(theta.size) * step
    r = obj.residuals(np.vstack([theta + e, theta - e]))
    return ((r[: theta.size] - r[theta.size :]) / (2 * step)).T


@pytest.mark.parametrize("weighting", ["peak", "log"])
def test_exact_jacobian_of_the_nonlinear_wiechert_equals_central_differences(weighting):
    cs = curves(TRUTH)
    obj = Objective(fit.make_space(model_class("nonlinear-wiechert"), cs), cs, weighting)
    theta = np.log(list(TRUTH.as_dict().values())) + 0.05  # off the optimum
    r, jac = obj.residuals_and_jacobian(theta)
    assert np.array_equal(r, obj.residuals(theta)[0])  # the same forces, bit for bit
    fd = central(obj, theta)
    err = np.max(np.abs(jac - fd), axis=0) / np.max(np.abs(fd), axis=0)
    assert np.all(err < 1e-6), err  # achieved 9.5e-8 (peak), 6.8e-8 (log): FD truncation


def test_exact_jacobian_through_a_gate_and_a_nonlinear_map():
    """Two-phase (the branches engage at delta) and Maxwell-Kelvin (parameters reach the
    network through its relaxation spectrum)."""
    tp = TwoPhaseWiechert(k0=60.0, k1=80.0, k2=30.0, b1=40.0, b2=900.0, kappa0=300.0, delta=1.1e-3)
    mk = model_class("maxwell-kelvin")(k0=80.0, k1=110.0, b1=36.0, k2=400.0, b2=9000.0)
    for truth in (tp, mk):
        cs = curves(truth)
        obj = Objective(fit.make_space(type(truth), cs), cs, "relative")
        theta = np.log(list(truth.as_dict().values())) - 0.03
        _, jac = obj.residuals_and_jacobian(theta)
        fd = central(obj, theta)
        err = np.max(np.abs(jac - fd), axis=0) / np.max(np.abs(fd), axis=0)
        assert np.all(err < 1e-7), (truth.name, err)  # achieved 8.8e-9 (two-phase), 1.8e-9 (M-K)


def test_sensitivity_run_keeps_the_kernel_force_bit_for_bit():
    for m in (
        TRUTH,
        TwoPhaseWiechert(k0=60.0, k1=80.0, k2=30.0, b1=40.0, b2=900.0, kappa0=300.0, delta=1.1e-3),
    ):
        pe, pb, pid, gated = kernel_params(m.network())
        x = RELAX.x[:, None].copy()
        out, ref = np.empty_like(x), np.empty_like(x)
        dout = np.empty((x.shape[0], 4 + 3 * pb.shape[1], 1))
        assert kernel.run_sensitivities(RELAX.t, x, pe, pb, pid, gated, out, dout)
        kernel.run(RELAX.t, x, pe, pb, pid, gated, ref)
        assert np.array_equal(out, ref)


@pytest.mark.parametrize("truth", [Kelvin(k0=80.0, k1=110.0, b1=36.0), TRUTH], ids=str)
def test_exact_and_finite_difference_fits_reach_the_same_optimum(truth):
    """Both converge (two starts: from one, the 8-parameter fit can end in another valley)."""
    cs = curves(truth, noise=1e-3)
    exact = fit.fit(truth.name, cs, starts=2, jacobian="exact")
    fd = fit.fit(truth.name, cs, starts=2, jacobian="fd")
    assert exact.jacobian == "exact" and fd.jacobian == "fd"
    assert exact.wls == pytest.approx(fd.wls, rel=1e-6)  # achieved 8e-15 (Kelvin), 3.2e-9 (NLW)
    assert exact.evaluations < fd.evaluations / 1.5  # achieved 1.76 x (Kelvin), 6.5 x (NLW)
