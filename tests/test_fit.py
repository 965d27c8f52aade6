"""Parameter identification: round trips, the ideal-step bias, measured data, uncertainty."""

import json
import math
from pathlib import Path

import numpy as np
import pytest

from tissuesim import fit, library, protocols
from tissuesim.cli import main
from tissuesim.curves import Curve, read_curve, read_si_curve
from tissuesim.protocols import History
from tissuesim.rheology import Kelvin, KelvinVoigt, NonlinearWiechert
from tissuesim.rheology.reference import reference_force
from tissuesim.simulate import simulate
from tissuesim.synthetic import sampled_curve

ECOFLEX = Path(__file__).parent / "data" / "ecoflex-compression-ramp" / "EF30_0T_A1.csv"
TRUTH = library.get("beef-liver-nonlinear").model_params()  # Table 4.4, nonlinear
RELAX = protocols.ramp_hold(4e-3, 750e-3 / 60, 60.0, 1e-3)  # thesis relaxation test
SLOW = protocols.ramp(3.6e-3, 20e-3 / 60, 1e-3)  # thesis constant-rate test
VALIDATION = protocols.ramp(3.6e-3, 100e-3 / 60, 1e-3)  # unseen 100 mm/min ramp


def reference_curve(model, history, rate_hz, noise=0.0, rng=None, name="reference") -> Curve:
    """A "measured" curve from the independent integrator (the model's own equations,
    solve_ivp), not from the engine being fitted; sampled at ``rate_hz`` [Hz], every
    corner of the history included, Gaussian noise ``noise`` [N]."""
    h = History.from_knots(history.knots_t, history.knots_x, 1.0 / rate_hz)
    f = reference_force(model, h)
    if noise > 0:
        f = f + rng.normal(0.0, noise, f.size)
    return Curve(t=h.t, x=h.x, f=f, source=name)


def thesis_curves(noise: float, seed: int = 7):
    rng = np.random.default_rng(seed)
    return [
        reference_curve(TRUTH, RELAX, 62.5, noise, rng, "relax"),
        reference_curve(TRUTH, SLOW, 62.5, noise, rng, "slow"),
    ]


TRUE_FORCE = {id(h): reference_force(TRUTH, h) for h in (RELAX, VALIDATION)}


def rel_rmse(model, history) -> float:
    """RMS difference [fraction of peak] between the fitted model (engine, 1 ms) and the
    truth (reference integrator)."""
    truth = TRUE_FORCE[id(history)]
    return float(np.sqrt(np.mean((simulate(model, history).force - truth) ** 2)) / truth.max())


def noise_floor(sigma: float, n: int) -> tuple[float, float]:
    """[N] range of the RMS of n residuals of pure noise sigma: 5 standard deviations
    of a sample standard deviation (1 / sqrt(2 n))."""
    return sigma * (1 - 5 / np.sqrt(2 * n)), sigma * (1 + 5 / np.sqrt(2 * n))


@pytest.fixture(scope="module")
def noisy_fits():
    data = thesis_curves(5e-3)
    return {
        ideal: fit.fit("nonlinear-wiechert", [fit.prepare(c, ideal) for c in data])
        for ideal in (False, True)
    }


def test_round_trip_predicts_an_unseen_ramp(noisy_fits):
    r = noisy_fits[False]
    # the fit reaches the noise floor (5 mN), not below it and not above (achieved 4.97
    # and 4.83 mN, 3771 and 676 samples: floor +-5.8 % and +-13.6 %)
    for c in r.curves:
        lo, hi = noise_floor(5e-3, c.samples)
        assert lo < c.rmse_N < hi
    # achieved 1.05e-3 (seeded noise; bound 3x)
    assert rel_rmse(r.model, VALIDATION) <= 3e-3


def test_ideal_step_predicts_the_relaxation_test_worse(noisy_fits):
    """The thesis's non-ideal-step effect: ignoring the loading biases the fit."""
    measured, ideal = (rel_rmse(noisy_fits[k].model, RELAX) for k in (False, True))
    assert noisy_fits[True].curves[0].ideal_step and not noisy_fits[False].curves[0].ideal_step
    assert ideal > 2 * measured  # achieved 7.76e-4 against 3.00e-4 (2.6x)


def test_ideal_step_bias_without_noise():
    data = thesis_curves(0.0)
    err = {
        ideal: rel_rmse(
            fit.fit("nonlinear-wiechert", [fit.prepare(c, ideal) for c in data]).model, VALIDATION
        )
        for ideal in (False, True)
    }
    # the truth is recovered in what it predicts (achieved 2.16e-5 of peak: the engine's
    # 16 ms steps against the reference's data; bound 4.6x)
    assert err[False] < 1e-4
    assert err[True] > 5 * err[False]  # achieved 4.22e-4 (19.5x)


def test_linear_wiechert_parameters_are_recovered_exactly():
    truth = library.get("beef-liver-A").model_params()  # Table 4.3 A
    rng = np.random.default_rng(0)
    ramp = protocols.ramp(3.6e-3, 20e-3 / 60, 1e-3)
    # data from the independent integrator (rtol 1e-10) and, apart, from the engine itself
    for make, rel in ((reference_curve, 4e-11), (sampled_curve, 1.5e-10)):
        curves = [fit.prepare(make(truth, h, 62.5, 0.0, rng)) for h in (RELAX, ramp)]
        got = fit.fit("wiechert", curves).model.as_dict()
        # the two branches may come out swapped
        if (got["b1"] / got["k1"] > got["b2"] / got["k2"]) != (
            truth.b1 / truth.k1 > truth.b2 / truth.k2
        ):
            got = {**got, "k1": got["k2"], "k2": got["k1"], "b1": got["b2"], "b2": got["b1"]}
        # achieved 3.3e-12 (reference data) and 1.4e-11 (engine data: where least squares
        # stops); bound about 10x
        for name, value in truth.as_dict().items():
            assert got[name] == pytest.approx(value, rel=rel), name


def test_standard_errors_equal_linear_regression(rng):
    """Kelvin-Voigt is linear in (k, b): its standard errors have a closed form."""
    truth = KelvinVoigt(k=200.0, b=50.0)
    h = protocols.cycles(4e-3, 5e-3, 2, 1e-3)
    curve = sampled_curve(truth, h, 100.0, 2e-3, rng)
    c = fit.prepare(curve)
    r = fit.fit("kelvin-voigt", [c])
    # ordinary least squares on F = k x + b v (v: the engine's per-step rate)
    v = np.diff(c.x_sim, prepend=0.0) / np.diff(c.t_sim, prepend=-1.0)
    a = np.column_stack([c.x_sim, v])[c.at]
    coef, res, *_ = np.linalg.lstsq(a, c.f, rcond=None)
    s2 = res[0] / (c.samples - 2)
    se = np.sqrt(np.diag(s2 * np.linalg.inv(a.T @ a)))
    # the optimiser reaches the regression's optimum where least squares stops
    # (achieved 1.2e-14 for k, 1.9e-11 for b); bound about 10x
    assert r.model.k == pytest.approx(coef[0], rel=2e-10)
    assert r.model.b == pytest.approx(coef[1], rel=2e-10)
    # the Jacobian is the kernel's exact sensitivity (no finite-difference bias: achieved
    # 2.7e-11 for both, at the optimiser's stopping point); bound about 10x
    assert r.std_errors["k"] == pytest.approx(se[0], rel=3e-10)
    assert r.std_errors["b"] == pytest.approx(se[1], rel=3e-10)
    assert not r.undetermined


def test_redundant_branch_is_flagged_undetermined():
    truth = Kelvin(k0=80.0, k1=110.0, b1=36.0)  # one branch: a Wiechert fit has one to spare
    rng = np.random.default_rng(1)
    c = fit.prepare(sampled_curve(truth, RELAX, 62.5, 1e-3, rng))
    r = fit.fit("wiechert", [c])
    assert r.curves[0].rmse_N < noise_floor(1e-3, c.samples)[1]  # achieved 0.9995 mN
    # exactly one branch is left without information (which one depends on the start)
    assert set(r.undetermined) in ({"k1", "b1"}, {"k2", "b2"})


def test_nelder_mead_baseline_reaches_the_noise_floor():
    data = thesis_curves(5e-3)
    r = fit.fit("nonlinear-wiechert", [fit.prepare(c) for c in data], optimizer="nm")
    assert r.optimizer == "nm" and r.cost == "rmse"
    # two curves at the 5 mN floor (achieved 9.79e-3; bound: each within its floor)
    assert r.rmse_sum_N < sum(noise_floor(5e-3, c.samples)[1] for c in r.curves)
    assert rel_rmse(r.model, VALIDATION) <= 3e-3  # achieved 1.08e-3 (seeded noise; 3x)


def test_ecoflex_regression():
    """Measured Ecoflex 00-30 ramp (tests/data, CC BY 4.0): the nonlinear model fits it.

    Acceptance is 1.5 % of peak; this code reaches 0.032 %, so a change that
    makes it 3x worse fails too.
    """
    r = fit.fit("nonlinear-wiechert", [fit.prepare(read_curve(ECOFLEX))])
    frac = r.curves[0].rmse_fraction_of_peak
    assert frac <= 1e-3  # achieved 3.24e-4
    assert r.discretisation_error < 1e-7  # achieved 6.6e-9; bound 15x


# ------------------------------------------------------------- the objective
WIECHERT = library.get("beef-liver-A").model_params()  # Table 4.3 A
OFFSET = 2e-3  # [N]


@pytest.fixture(scope="module")
def offset_objective():
    """Two curves of different lengths whose data are the model's force plus OFFSET: the
    linear engine is exact, so every residual is the offset."""
    histories = (protocols.ramp_hold(4e-3, 750e-3 / 60, 8.0, 1e-3), SLOW)
    curves = []
    for h in histories:
        c = sampled_curve(WIECHERT, h, 50.0)
        curves.append(fit.prepare(Curve(t=c.t, x=c.x, f=c.f + OFFSET, source="offset")))
    obj = fit.Objective(fit.make_space(type(WIECHERT), curves), curves)
    theta = np.log([WIECHERT.as_dict()[n] for n in obj.space.names])
    return obj, theta


def test_objective_costs_of_a_known_offset(offset_objective):
    """The thesis cost is the sum of per-curve RMSE (2 x offset); the weighted residuals
    are the offset over each curve's peak and sqrt(samples), so each curve adds
    (offset / peak)^2 to the sum of squares whatever its length."""
    obj, theta = offset_objective
    assert [c.samples for c in obj.curves] == [417, 541]
    assert obj.rmse_sum(theta)[0] == pytest.approx(2 * OFFSET, rel=1e-12)  # achieved 9.5e-14
    r = obj.residuals(theta)[0]
    n0 = obj.curves[0].samples
    for block, c in ((r[:n0], obj.curves[0]), (r[n0:], obj.curves[1])):
        # round-off of the exact engine (achieved <= 6.1e-13; bound 16x)
        assert np.allclose(block, -OFFSET / (c.peak * np.sqrt(c.samples)), rtol=1e-11, atol=0)
        assert block @ block == pytest.approx((OFFSET / c.peak) ** 2, rel=1e-11)


def test_objective_batches_and_counts_parameter_sets(offset_objective):
    obj, theta = offset_objective
    before = obj.evaluations
    batch = np.vstack([theta, theta + 0.1, theta - 0.1])
    forces = obj.forces(batch)
    assert obj.evaluations == before + 3
    assert [f.shape for f in forces] == [(c.samples, 3) for c in obj.curves]
    alone = obj.forces(theta + 0.1)  # the batch's column equals the set run alone
    assert all(np.array_equal(f[:, 1], a[:, 0]) for f, a in zip(forces, alone, strict=True))


def test_an_overflowing_set_gets_a_large_finite_residual(offset_objective):
    """kappa far beyond its bounds overflows the exponentials: that set's forces are NaN, its
    residuals 1000 peak-normalised units (finite, so least squares can step away), its
    thesis cost inf; the other sets of the batch are unaffected."""
    curves = offset_objective[0].curves
    obj = fit.Objective(fit.make_space(NonlinearWiechert, curves), curves)
    good = obj.space.start
    bad = good.copy()
    bad[obj.space.names.index("kappa0")] = np.log(1e6)  # [1/m]: exp(1e6 x 4 mm)
    forces = obj.forces(np.vstack([good, bad]))
    assert obj.evaluations == 2  # a fresh objective counts from zero
    assert all(np.all(np.isnan(f[:, 1])) and np.all(np.isfinite(f[:, 0])) for f in forces)
    r = obj.residuals(np.vstack([good, bad]))
    assert np.array_equal(r[0], obj.residuals(good)[0])
    weights = np.concatenate(
        [np.full(c.samples, 1 / (c.peak * np.sqrt(c.samples))) for c in curves]
    )
    assert np.allclose(r[1], 1e3 * weights, rtol=1e-15, atol=0)
    assert obj.rmse_sum(np.vstack([good, bad]))[1] == np.inf


@pytest.mark.parametrize("near_upper_bound", [False, True])
def test_jacobian_equals_central_differences(offset_objective, near_upper_bound):
    """Forward differences in one batch, stepping inwards at the upper bound."""
    obj, theta = offset_objective
    if near_upper_bound:
        theta = np.minimum(theta, obj.space.upper - 1e-7)
        theta[0] = obj.space.upper[0] - 1e-7
    seen = []
    residuals = obj.residuals

    def spy(thetas):
        seen.append(np.atleast_2d(thetas))
        return residuals(thetas)

    obj.residuals = spy  # the instance attribute shadows the method for this call only
    try:
        J = obj.jacobian(theta)
    finally:
        del obj.residuals
    assert len(seen) == 1 and seen[0].shape == (theta.size + 1, theta.size)  # one batch
    assert np.all(seen[0] <= obj.space.upper)  # every column inside the bounds
    h = 1e-5
    central = np.column_stack(
        [
            (obj.residuals(theta + h * e)[0] - obj.residuals(theta - h * e)[0]) / (2 * h)
            for e in np.eye(theta.size)
        ]
    )
    # forward-difference truncation ~ step / 2 relative (achieved 5.0e-7); bound 8x
    assert np.max(np.abs(J - central)) <= 4e-6 * np.max(np.abs(central))


def test_ideal_step_leaves_a_ramp_alone():
    c = fit.prepare(read_curve(ECOFLEX), ideal_step=True)
    assert not c.ideal_step and c.samples == 1202


def test_cli_fit_json_area_and_saved_tissue(tmp_path, capsys):
    png = tmp_path / "fit.png"
    code = main(
        [
            "fit",
            "--model",
            "nonlinear-wiechert",
            "--curve",
            str(ECOFLEX),
            "--area",
            "1963.5mm2",
            "--json",
            "--plot",
            str(png),
            "--save-tissue",
            "ecoflex",
        ]
    )
    assert code == 0
    report = json.loads(capsys.readouterr().out)
    res = report["results"][0]
    for key in (
        "params",
        "curves",
        "std_errors",
        "correlations",
        "aic",
        "bic",
        "optimizer",
        "evaluations",
        "wall_time_s",
        "specific_params",
    ):
        assert key in res
    assert res["curves"][0]["rmse_fraction_of_peak"] <= 1e-3  # achieved 3.24e-4
    # Eqs. 4.9-4.10 scalings: one multiplication each, round-off only
    assert res["specific_params"]["k0"] == pytest.approx(res["params"]["k0"] / 1963.5e-6, rel=1e-14)
    assert res["reference_params_400mm2"]["b1"] == pytest.approx(
        res["params"]["b1"] * 400 / 1963.5, rel=1e-14
    )
    assert png.stat().st_size > 0
    # the saved entry runs by name, and as specific values on another area
    entry = library.get("ecoflex")
    assert entry.provenance_files() == [str(ECOFLEX.resolve())]
    assert entry.specific_params().k1 == pytest.approx(res["specific_params"]["k1"], rel=1e-14)
    out = tmp_path / "s.csv"
    assert (
        main(
            [
                "simulate",
                "--tissue",
                "ecoflex",
                "--protocol",
                "ramp",
                "--depth",
                "10mm",
                "--rate",
                "10mm/min",
                "--dt",
                "10ms",
                "--out",
                str(out),
                "--no-plot",
            ]
        )
        == 0
    )
    f = read_si_curve(out).f
    meas = read_curve(ECOFLEX)
    # fit -> saved specific entry -> simulated at 10 ms: achieved -0.25 % (bound 2x)
    assert f[-1] == pytest.approx(np.interp(10e-3, meas.x, meas.f), rel=5e-3)
    # a name can only be used once
    capsys.readouterr()
    assert (
        main(["fit", "--model", "kelvin", "--curve", str(ECOFLEX), "--save-tissue", "ecoflex"]) == 2
    )
    assert "already exists" in capsys.readouterr().err


def test_cli_model_all_ranks_the_nonlinear_model_first(capsys):
    assert main(["fit", "--model", "all", "--curve", str(ECOFLEX), "--json", "--starts", "1"]) == 0
    report = json.loads(capsys.readouterr().out)
    ranked = [r["model"] for r in report["results"]]
    assert sorted(ranked) == sorted(fit.FIT_ORDER)
    # a progressive (exponential) model wins: the 3-branch nonlinear Wiechert since it was
    # added, the 2-branch one or the two-phase model before
    assert ranked[0] in ("nonlinear-wiechert-n", "nonlinear-wiechert", "two-phase")
    # the ranking is by BIC, recomputed here from what each result reports (its per-curve
    # RMSE as a fraction of peak and sample counts, its parameter count; a regularised
    # spectrum's effective one): BIC = n ln(SSR / n) + p ln n, SSR the sum of squared
    # residuals / peak
    bics = []
    for res in report["results"]:
        n = sum(c["samples"] for c in res["curves"])
        ssr = sum(c["samples"] * c["rmse_fraction_of_peak"] ** 2 for c in res["curves"])
        p = res.get("regularisation", {}).get("effective_parameters", len(res["params"]))
        bics.append(n * np.log(ssr / n) + p * np.log(n))
        assert res["bic"] == pytest.approx(bics[-1], rel=1e-12, abs=1e-9)  # round-off
    assert np.all(np.diff(bics) >= 0), dict(zip(ranked, bics, strict=True))


def test_fit_all_ranks_by_bic_alone(monkeypatch):
    """Stub fits whose AIC, RMSE and fitting order all disagree with their BIC order."""
    from types import SimpleNamespace

    n = len(fit.FIT_ORDER)
    step = next(k for k in range(5, n) if math.gcd(k, n) == 1)
    bic = {name: (step * i) % n for i, name in enumerate(fit.FIT_ORDER)}  # a permutation
    from tissuesim.fit import optimizers

    monkeypatch.setattr(
        optimizers,
        "fit",
        lambda name, curves, optimizer, **kw: SimpleNamespace(
            name=name, bic=float(bic[name]), aic=-float(bic[name]), rmse_sum_N=-float(bic[name])
        ),
    )
    ranked = [r.name for r in fit.fit_all([])]
    assert ranked == sorted(fit.FIT_ORDER, key=bic.get)


@pytest.mark.parametrize(
    ("content", "message"),
    [
        ("time_s,depth_m\n0,0\n1,1\n", "missing column 'force_N'"),
        ("time_s,depth_m,force_N\n0,0,0\n1,abc,1\n", "not a number"),
        ("time_s,depth_m,force_N\n0,0,0\n2,1,1\n1,2,2\n", "does not increase"),
        ("time_s,depth_m,force_N\n0,0,0\n1,nan,1\n", "not finite"),
        ("", "empty"),
        ("meta\nTime (s),Compression (in),Load (lbf)\n0,0,0\n1,1,1\n", "missing column"),
        ("time_s,depth_m,force_N\n0,0,0\n1,0.001,0\n", "zero everywhere"),
    ],
)
def test_bad_curve_files_are_one_line_and_exit_2(content, message, tmp_path, capsys):
    p = tmp_path / "bad.csv"
    p.write_text(content)
    plot = tmp_path / "fit.png"
    assert main(["fit", "--curve", str(p), "--plot", str(plot)]) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1 and "Traceback" not in err
    assert not plot.exists()


def test_bad_options(capsys):
    for argv, message in (
        (["--model", "nonsense"], "unknown model"),
        (["--optimizer", "lsq", "--cost", "rmse"], "least squares"),
        (["--area", "-4mm2"], "area"),
        (["--area", "400"], "unit"),
    ):
        assert main(["fit", "--curve", str(ECOFLEX), *argv]) == 2
        err = capsys.readouterr().err
        assert message in err and err.count("\n") == 1
