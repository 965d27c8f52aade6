"""QLV with a regularised discrete spectrum: the model, its closed form, the penalised NNLS
at both ends of the penalty, the recovery of a known spectrum, and the leave-one-out
choice of the penalty."""

import math
from pathlib import Path

import numpy as np
import pytest
from scipy.optimize import lsq_linear

from tissuesim import fit, protocols
from tissuesim.curves import Curve
from tissuesim.errors import ParameterError
from tissuesim.fit.spectrum import SpectrumProblem, fit_spectrum, penalised_nnls
from tissuesim.fit.validation import predict
from tissuesim.rheology import MODELS, SpectrumQLV
from tissuesim.rheology.qlv_spectrum import PER_DECADE, TAU_FIRST, spectrum_times

POWER_LAW = Path(__file__).parent / "data" / "synthetic-multirate" / "power-law"


def ramp_hold_closed_form(m: SpectrumQLV, rate: float, t_ramp: float, t: np.ndarray):
    """F(t) of a ramp x = rate t to t_ramp, then held: every term's convolution in closed
    form, ``int_0^tr e^(-(t - s)/tau) A B r e^(B r s) ds``."""
    tr = np.minimum(t, t_ramp)
    f = m.g_inf * m.elastic_force(rate * tr)
    for g, tau in zip(m.g, m.tau, strict=True):
        lam = 1.0 / tau + m.B * rate
        h = m.A * m.B * rate * (np.exp(m.B * rate * tr) - np.exp(-tr / tau)) / lam
        f = f + g * h * np.exp(-(t - tr) / tau)
    return f


def bump(tau: np.ndarray) -> np.ndarray:
    """A smooth spectrum: a Gaussian in log10 tau about 0.1 s, total 0.72."""
    return 0.12 * np.exp(-0.5 * ((np.log10(tau) + 1.0) / 0.8) ** 2)


def closed_form_curves(m: SpectrumQLV, ramps=(0.05, 0.5, 5.0), hold=20.0, noise=0.0, seed=0):
    """Ramps to 3 mm held to ``hold`` s: 1 ms samples on the ramp and its first 50 ms of
    hold, every 50 ms after (the hold is exact at any step)."""
    rng = np.random.default_rng(seed)
    out = []
    for ramp in ramps:
        t = np.concatenate([np.arange(0.0, ramp + 0.05, 1e-3), np.arange(ramp + 0.1, hold, 0.05)])
        t = np.append(t, hold)
        f = ramp_hold_closed_form(m, 3e-3 / ramp, ramp, t)
        f = f + rng.normal(0.0, noise * f.max(), f.size)
        out.append(fit.prepare(Curve(t, 3e-3 * np.minimum(t / ramp, 1.0), f, f"{ramp:g} s")))
    return out


def test_the_grid_rule():
    """3 per decade from 1 ms to the longest record, evenly in ln tau."""
    tau = spectrum_times(100.0)
    assert tau.size == 16 and tau[0] == TAU_FIRST and tau[-1] == pytest.approx(100.0)
    assert np.allclose(np.diff(np.log10(tau)), 1.0 / PER_DECADE)
    assert spectrum_times(20.0).size == round(PER_DECADE * math.log10(2e4)) + 1
    with pytest.raises(ParameterError, match="record"):
        spectrum_times(5e-3)


def test_registered_and_read_as_a_qlv():
    """Flat names ``A, B, g_i, tau_i`` (the CLI's --param); a weight may be 0."""
    assert MODELS["qlv-spectrum"] is SpectrumQLV
    m = SpectrumQLV.from_dict(
        {"A": 0.02, "B": 800.0, "g1": 0.0, "g2": 0.3, "tau1": 1e-3, "tau2": 1}
    )
    assert m.g == (0.0, 0.3) and m.g_inf == pytest.approx(0.7)
    assert m.replace(B=700.0).B == 700.0 and m.scaled(2.0).A == 0.04
    with pytest.raises(ParameterError, match="branches"):
        SpectrumQLV.parameter_names(4)
    with pytest.raises(ParameterError, match="parallel network"):
        m.network()


def test_a_ramp_hold_is_its_closed_form():
    """The compiled step at 1 ms against every term's convolution in closed form: second
    order in the step (sigma_e linear over a step; exact during the hold)."""
    tau = spectrum_times(5.0)
    m = SpectrumQLV(A=0.02, B=800.0, g=tuple(bump(tau)), tau=tuple(tau))
    errors = []
    for dt in (2e-3, 1e-3):
        h = protocols.ramp_hold(3e-3, 3e-3 / 0.5, 4.5, dt)
        exact = ramp_hold_closed_form(m, 3e-3 / 0.5, 0.5, h.t)
        errors.append(np.max(np.abs(m.simulate(h.t, h.x) - exact)) / exact.max())
    assert errors[1] < 4e-6  # achieved 1.6e-6
    assert errors[0] / errors[1] == pytest.approx(4.0, rel=0.1)


def test_the_columns_superpose_to_the_model():
    """The fit's unit responses times the weights are the model's own simulation (the
    weights normalised into A and fractions by from_weights)."""
    curves = closed_form_curves(SpectrumQLV(A=0.02, B=800.0, g=(0.3,), tau=(0.2,)))
    prob = SpectrumProblem(curves)
    c = np.concatenate([[0.005], 0.01 * bump(prob.tau)])
    m = SpectrumQLV.from_weights(750.0, c[0], c[1:], prob.tau)
    assert m.A == pytest.approx(c.sum(), rel=1e-15)
    for j, curve in enumerate(curves):
        f = prob.columns(j, (750.0,)) @ c
        assert np.max(np.abs(f - predict(m, curve))) <= 1e-13 * np.max(f)


def test_no_penalty_is_plain_nnls():
    """lam = 0: the QR-reduced Lawson-Hanson solve equals scipy's bounded-variable least
    squares on the full weighted columns (another algorithm on another matrix)."""
    tau = spectrum_times(20.0)
    truth = SpectrumQLV(A=0.02, B=800.0, g=tuple(bump(tau)), tau=tuple(tau))
    curves = closed_form_curves(truth, noise=2e-3)
    prob = SpectrumProblem(curves)
    r, z, _ = prob.system((800.0,), [0, 1, 2])
    ours = penalised_nnls(r, z, 0.0 * prob.d)
    m = np.vstack([prob.columns(j, (800.0,)) * prob.w[j][:, None] for j in range(3)])
    f = np.concatenate([c.f * w for c, w in zip(curves, prob.w, strict=True)])
    ref = lsq_linear(m, f, bounds=(0.0, np.inf), method="bvls", tol=1e-14).x
    assert np.count_nonzero(ours == 0) >= 3  # the constraint is active: spiky weights
    assert np.max(np.abs(ours - ref)) <= 1e-9 * np.max(ref)  # achieved 7e-13


def test_an_infinite_penalty_is_a_straight_spectrum():
    """lam -> inf: the second differences vanish, c_i = p (1 - s_i) + q s_i along the
    grid (s_i = i / (N - 1)), and the weights are the NNLS of the three columns of that
    family (the equilibrium, p's and q's), solved directly."""
    tau = spectrum_times(20.0)
    truth = SpectrumQLV(A=0.02, B=800.0, g=tuple(bump(tau)), tau=tuple(tau))
    curves = closed_form_curves(truth, noise=2e-3)
    prob = SpectrumProblem(curves)
    lam = 1e12
    ours, _ = prob.solve((800.0,), lam, [0, 1, 2])
    s = np.linspace(0.0, 1.0, tau.size)
    basis = np.zeros((tau.size + 1, 3))
    basis[0, 0], basis[1:, 1], basis[1:, 2] = 1.0, 1.0 - s, s
    m = np.vstack([prob.columns(j, (800.0,)) * prob.w[j][:, None] for j in range(3)])
    f = np.concatenate([c.f * w for c, w in zip(curves, prob.w, strict=True)])
    ref = basis @ lsq_linear(m @ basis, f, bounds=(0.0, np.inf), method="bvls", tol=1e-14).x
    assert np.max(np.abs(np.diff(ours[1:], 2))) <= 1e-9 * np.max(ours)  # achieved 1.8e-12
    assert np.max(np.abs(ours - ref)) <= 1e-9 * np.max(ref)  # achieved 7e-12


def test_a_known_spectrum_is_recovered_from_noiseless_curves():
    """Three ramps (0.05, 0.5, 5 s) and holds in closed form from a smooth spectrum on the
    grid, fitted without penalty (the outer search for B included): the weights within
    1e-3 (the largest is 0.12), B within 1e-5 (the 1 ms step's error on the ramps, about
    1e-6 of peak, is all that separates the data from the model)."""
    tau = spectrum_times(20.0)
    truth = SpectrumQLV(A=0.02, B=800.0, g=tuple(bump(tau)), tau=tuple(tau))
    r = fit_spectrum(closed_form_curves(truth), lambdas=[0.0])
    assert r.model.tau == pytest.approx(truth.tau, rel=1e-12)
    assert np.max(np.abs(np.subtract(r.model.g, truth.g))) < 1e-3  # achieved 4.9e-4
    assert r.model.B == pytest.approx(800.0, rel=1e-5)  # achieved 3.9e-6
    assert r.model.A == pytest.approx(0.02, rel=3e-4)  # achieved 1.3e-4
    assert max(c.rmse_fraction_of_peak for c in r.curves) < 2e-6


def _power_law_noisy(noise: float, seed: int):
    """The power-law set's noiseless law (its truth_N column) with new Gaussian noise of
    ``noise`` x the largest peak; the ramp and 2 s of hold, every 100th sample after."""
    rng = np.random.default_rng(seed)
    curves, truths = [], []
    for ramp in (0.1, 1.0, 10.0, 100.0):
        t, x, _, f = np.loadtxt(POWER_LAW / f"ramp-hold-{ramp:g}s.csv", delimiter=",", skiprows=1).T
        end, _ = fit.loading_end(x, t)
        keep = t <= t[end] + 2.0
        keep[::100] = keep[-1] = True
        noisy = f + rng.normal(0.0, noise * 0.136, f.size)
        curves.append(fit.prepare(Curve(t[keep], x[keep], noisy[keep], f"{ramp:g} s")))
        truths.append(f[keep])
    return curves, truths


def test_leave_one_out_chooses_a_penalty_that_predicts_a_left_out_rate():
    """The power-law law (no member of the family) with 1 % noise, fitted to the ramps of 1,
    10 and 100 s: the penalty chosen by leave-one-curve-out predicts the left-out 0.1 s
    ramp's law better than plain NNLS (lam = 0: a spiky spectrum) and than the straight
    spectrum (the largest lam). Achieved 0.18 % of peak against 0.70 % and 0.64 %."""
    curves, truths = _power_law_noisy(0.01, seed=1)
    chosen = fit_spectrum(curves[1:])
    reg = chosen.regularisation
    lam = reg["lambda"]
    assert reg["lambda_chosen_by"] == "leave-one-curve-out"
    assert reg["lambdas"][0] < lam < reg["lambdas"][-1]
    assert reg["cross_validation_cost"][reg["lambdas"].index(lam)] == min(
        reg["cross_validation_cost"]
    )

    def left_out_error(model):
        return np.sqrt(np.mean((predict(model, curves[0]) - truths[0]) ** 2)) / curves[0].peak

    err = left_out_error(chosen.model)
    for end in (0.0, reg["lambdas"][-1]):
        assert err < 0.6 * left_out_error(fit_spectrum(curves[1:], lambdas=[end]).model)
    rough = np.linalg.norm(np.diff(chosen.model.g, 2))
    spiky = np.linalg.norm(np.diff(fit_spectrum(curves[1:], lambdas=[0.0]).model.g, 2))
    assert rough < 0.05 * spiky  # achieved 0.003


def test_the_cross_validation_cost_is_the_left_out_fit():
    """A cross-validation cost the fit reports, recomputed by another path: the fit to the
    1 s and 100 s ramps at that lam alone (the same grid and force scale: the longest
    record and the largest peak stay), simulated under the 10 s ramp's history
    (validation.predict)."""
    curves, _ = _power_law_noisy(0.01, seed=1)
    three = curves[1:]
    lam = 1e-2
    prob = SpectrumProblem(three)
    model = fit_spectrum([three[0], three[2]], lambdas=[lam]).model
    assert model.tau == pytest.approx(tuple(prob.tau), rel=1e-12)
    r = (predict(model, three[1]) - three[1].f) * prob.w[1]
    # the folds search B on the fine points, the fit refines it: achieved 3e-5
    assert prob.left_out_cost(lam, 1) == pytest.approx(float(r @ r), rel=1e-4)


def test_one_curve_takes_generalised_cross_validation():
    tau = spectrum_times(20.0)
    truth = SpectrumQLV(A=0.02, B=800.0, g=tuple(bump(tau)), tau=tuple(tau))
    (curve,) = closed_form_curves(truth, ramps=(0.5,), noise=5e-3)
    r = fit.fit("qlv-spectrum", [curve])
    assert r.regularisation["lambda_chosen_by"] == "generalised cross-validation"
    assert r.curves[0].rmse_fraction_of_peak < 6e-3  # the noise: 5e-3 of peak
    assert 1.0 < r.regularisation["effective_parameters"] < len(r.model.g) + 2
    assert set(r.std_errors) == {"A", "B"}
    summary = r.summary()
    assert summary["model"] == "qlv-spectrum" and summary["regularisation"]["lambda"] > 0


def test_simulate_takes_its_parameters_on_the_command_line(tmp_path):
    """``simulate --model qlv-spectrum --param ...``: A [N], B [1/m], g bare, tau [s]."""
    from tissuesim.cli import main
    from tissuesim.curves import read_si_curve

    out = tmp_path / "f.csv"
    params = ["A=20mN", "B=0.8/mm", "g1=0.3", "g2=0", "tau1=10ms", "tau2=1s"]
    args = ["simulate", "--model", "qlv-spectrum", *(f"--param={p}" for p in params)]
    assert (
        main([*args, "--protocol", "ramp-hold", "--hold", "2s", "--out", str(out), "--no-plot"])
        == 0
    )
    curve = read_si_curve(out)
    m = SpectrumQLV(A=0.02, B=800.0, g=(0.3, 0.0), tau=(0.01, 1.0))
    assert np.array_equal(curve.f, m.simulate(curve.t, curve.x))
