"""The nonlinear Wiechert element with a regularised discrete spectrum: its limits against
independent paths, the fit's columns, the recovery of a known spectrum, the distributed
tissue at 1 ms, the library."""

import numpy as np
import pytest
from scipy.optimize import lsq_linear

from tissuesim import fit, library, protocols, scene
from tissuesim.cli import main
from tissuesim.curves import Curve
from tissuesim.errors import ParameterError
from tissuesim.fit.spectrum import SpectrumProblem, fit_spectrum, penalised_nnls
from tissuesim.fit.validation import predict
from tissuesim.indenters import Indenter
from tissuesim.palpation import Palpation, palpate
from tissuesim.rheology import (
    MODELS,
    GeneralizedMaxwell,
    NonlinearWiechertN,
    SpectrumWiechert,
    closed_form,
)
from tissuesim.rheology.qlv_spectrum import spectrum_times
from tissuesim.rheology.reference import reference_force
from tissuesim.simulate import simulate
from tissuesim.tissue import GridSpec

TAU = spectrum_times(20.0)
K = 30.0 * np.exp(-0.5 * ((np.log10(TAU) + 1.0) / 0.8) ** 2)  # a smooth spectrum [N/m]
TRUTH = SpectrumWiechert(k0=4.0, kappa0=500.0, kappa=700.0, k=tuple(K), tau=tuple(TAU))


def as_branches(m: SpectrumWiechert) -> NonlinearWiechertN:
    """The same element as the thesis's n-branch model (its positive branches only)."""
    on = [j for j, k in enumerate(m.k) if k > 0]
    return NonlinearWiechertN(
        k0=m.k0,
        kappa0=m.kappa0,
        k=tuple(m.k[j] for j in on),
        b=tuple(m.k[j] * m.tau[j] for j in on),
        kappa=(m.kappa,) * len(on),
    )


def reference_curves(m: SpectrumWiechert, ramps=(0.05, 0.5, 5.0), hold=20.0):
    """Ramps to 3 mm held to ``hold`` s by the reference integrator (scipy's Radau on the
    thesis's equations: independent of the engine), 1 ms samples on the ramp and its first
    50 ms of hold, every 50 ms after."""
    out = []
    for ramp in ramps:
        t = np.concatenate([np.arange(0.0, ramp + 0.05, 1e-3), np.arange(ramp + 0.1, hold, 0.05)])
        t = np.append(t, hold)
        x = 3e-3 * np.minimum(t / ramp, 1.0)
        f = reference_force(as_branches(m), protocols.from_samples(t, x))
        out.append(fit.prepare(Curve(t, x, f, f"{ramp:g} s")))
    return out


def test_registered_with_its_flat_names():
    assert MODELS["nonlinear-wiechert-spectrum"] is SpectrumWiechert
    values = {"k0": 4.0, "kappa0": 500.0, "kappa": 700.0, "k1": 0.0, "k2": 3.0}
    m = SpectrumWiechert.from_dict({**values, "tau1": 1e-3, "tau2": 1.0})
    assert m.as_dict() == {**values, "tau1": 1e-3, "tau2": 1.0}
    assert m.scaled(2.0).k == (0.0, 6.0) and m.scaled(2.0).tau == m.tau
    assert m.area_scaled_fields() == ("k0", "k1", "k2")
    with pytest.raises(ParameterError, match="tau2"):
        SpectrumWiechert.from_dict({**values, "tau1": 1e-3})
    with pytest.raises(ParameterError, match="branches"):
        SpectrumWiechert.parameter_names(5)


def test_linear_springs_are_the_generalized_maxwell_closed_form():
    """kappa0 = kappa = 0: the generalized Maxwell model on the grid, by superposition of
    ramps (no time stepping); a branch of zero weight carries no force."""
    k = K.copy()
    k[[0, 5]] = 0.0
    m = SpectrumWiechert(k0=4.0, kappa0=0.0, kappa=0.0, k=tuple(k), tau=tuple(TAU))
    on = k > 0
    gm = GeneralizedMaxwell(k0=4.0, k=tuple(k[on]), b=tuple(k[on] * TAU[on]))
    h = protocols.ramp_hold(3e-3, 3e-3 / 0.5, 5.0, 1e-3)
    exact = closed_form.response(gm, h)
    assert np.max(np.abs(simulate(m, h).force - exact)) <= 1e-12 * exact.max()  # 2e-15


def test_a_ramp_hold_is_the_reference_integrator():
    """Exponential springs: the engine at 1 ms against Radau on the thesis's equations,
    second order in the step."""
    errors = []
    for dt in (2e-3, 1e-3):
        h = protocols.ramp_hold(3e-3, 3e-3 / 0.5, 5.0, dt)
        ref = reference_force(as_branches(TRUTH), h)
        errors.append(np.max(np.abs(simulate(TRUTH, h).force - ref)) / ref.max())
    assert errors[1] < 4e-6  # achieved 1.7e-6
    assert errors[0] / errors[1] == pytest.approx(4.0, rel=0.1)


def test_the_columns_superpose_to_the_model():
    """The fit's unit branches times the weights, plus k0's closed-form column, are the
    model's own simulation (zero weights included)."""
    curves = reference_curves(TRUTH, ramps=(0.5,), hold=5.0)
    prob = SpectrumProblem(curves, model=SpectrumWiechert)
    c = np.concatenate([[4.0], K[: prob.tau.size]])
    c[3] = 0.0
    m = SpectrumWiechert(
        k0=4.0, kappa0=450.0, kappa=650.0, k=tuple(c[1:]), tau=tuple(float(v) for v in prob.tau)
    )
    f = prob.columns(0, (650.0, 450.0)) @ c
    assert np.max(np.abs(f - predict(m, curves[0]))) <= 1e-13 * np.max(f)


def test_the_extended_factors_are_the_least_squares_of_all_columns():
    """The branches' QR extended by k0's column (the nested search's shortcut) against
    scipy's bounded-variable least squares on the full weighted columns, lam = 0."""
    curves = reference_curves(TRUTH, ramps=(0.05, 0.5), hold=5.0)
    prob = SpectrumProblem(curves, model=SpectrumWiechert)
    theta = (680.0, 520.0)
    r, z, rho = prob.system(theta, [0, 1])
    ours = penalised_nnls(r, z, 0.0 * prob.d)
    m = np.vstack([prob.columns(j, theta) * prob.w[j][:, None] for j in range(2)])
    f = np.concatenate([c.f * w for c, w in zip(curves, prob.w, strict=True)])
    ref = lsq_linear(m, f, bounds=(0.0, np.inf), method="bvls", tol=1e-14)
    assert np.max(np.abs(ours - ref.x)) <= 1e-10 * np.max(ref.x)  # achieved 7.7e-14
    res = r @ ours - z
    assert float(res @ res) + rho == pytest.approx(2 * ref.cost, rel=1e-10)  # 3e-14


def test_a_known_spectrum_is_recovered_from_noiseless_curves():
    """Three ramps (0.05, 0.5, 5 s) and holds of the full element (one element of 14
    branches; the fit's columns are 14 one-branch elements and a closed form), fitted
    without penalty, both exponents searched: the weights within 1e-4 of the largest, the
    exponents within 1e-6."""
    curves = []
    for c in reference_curves(TRUTH):
        f = predict(TRUTH, c)
        curves.append(fit.prepare(Curve(c.t, c.x, f, c.name)))
    m = fit_spectrum(curves, lambdas=[0.0], model=SpectrumWiechert).model
    assert m.tau == pytest.approx(TRUTH.tau, rel=1e-12)
    assert np.max(np.abs(np.subtract(m.k, K))) < 1e-4 * K.max()  # achieved 4.9e-5
    assert m.kappa == pytest.approx(700.0, rel=1e-6) and m.kappa0 == pytest.approx(500.0, rel=1e-6)
    assert m.k0 == pytest.approx(4.0, rel=1e-5)


def test_the_reference_integrator_s_curves_are_fitted_to_its_accuracy():
    """The same curves by the reference integrator (Radau on the thesis's equations): the
    engine's 1 ms step is all that separates them (the true set's RMSE under the engine:
    4.1e-5, 7.9e-6 and 2.1e-7 of peak), and the fit without penalty does at least as well
    (the sum of the curves' squared RMSE over peak, its cost), the exponents within 2e-4.
    The weights are not determined by such differences (the largest error, on the fast
    branches, 20 % of the largest weight): what the penalty is for."""
    curves = reference_curves(TRUTH)
    r = fit_spectrum(curves, lambdas=[0.0], model=SpectrumWiechert)
    truth = sum(np.mean((predict(TRUTH, c) - c.f) ** 2) / c.peak**2 for c in curves)
    assert sum(cf.rmse_fraction_of_peak**2 for cf in r.curves) <= truth
    assert r.model.kappa == pytest.approx(700.0, rel=2e-4)
    assert r.model.kappa0 == pytest.approx(500.0, rel=2e-4)


def test_the_distributed_tissue_at_1_ms_is_the_element_times_the_area():
    """A punch larger than the patch presses every node to its own depth: the 1 ms tissue
    step (the contact kernel, its fast pass and the stiff 1 ms branches) gives the element x
    area at every sample; the same network as the thesis's n-branch model, node for node."""
    area = 0.02 * 0.02
    specific = TRUTH.scaled(1.0 / area)  # per m^2: TRUTH over the 20 mm patch
    history = protocols.ramp_hold(3e-3, 100e-3 / 60, 0.3, 1e-3)
    grid = GridSpec(4, 4, 0.02 / 4)
    spec = scene.SceneSpec(arm="mocap", indenter=Indenter("flat", 0.03), grid=grid)
    rec = palpate(Palpation(spec, specific, history, frames_every=0))
    commanded = protocols.from_samples(rec.t, rec["depth_cmd_m"])
    expected = simulate(specific.scaled(area), commanded).force
    assert np.abs(rec["force_N"] - expected).max() <= 1e-11 * expected.max()  # 6.4e-14
    branches = palpate(Palpation(spec, as_branches(specific), history, frames_every=0))
    assert np.abs(rec["force_N"] - branches["force_N"]).max() <= 1e-12 * expected.max()


def _save_fit(tmp_path, name: str, hold: float) -> str:
    files = []
    for c in reference_curves(TRUTH, ramps=(0.5, 5.0), hold=hold):
        path = tmp_path / f"{name}-{c.name.replace(' ', '')}.csv"
        np.savetxt(
            path,
            np.column_stack([c.t, c.x, c.f]),
            delimiter=",",
            header="time_s,depth_m,force_N",
            comments="",
        )
        files += ["--curve", str(path)]
    assert (
        main(["fit", "--model", "nonlinear-wiechert-spectrum", *files, "--save-tissue", name]) == 0
    )


def test_fit_saves_it_as_a_library_tissue_that_simulates(tmp_path, capsys):
    """A network model: ``fit --save-tissue`` stores it and ``simulate --tissue`` runs it;
    two entries on grids of other sizes (records of 10 and 6 s) are checked together."""
    _save_fit(tmp_path, "spectrum", hold=10.0)
    out = capsys.readouterr().out
    assert "smoothness" in out and "saved tissue 'spectrum'" in out
    _save_fit(tmp_path, "spectrum-short", hold=6.0)
    capsys.readouterr()
    entries = [library.get("spectrum"), library.get("spectrum-short")]
    assert [len(e.model_params().k) for e in entries] == [13, 12]
    assert all(s.usable for s in library.check(entries).values())
    out_csv = str(tmp_path / "s.csv")
    code = main(
        [
            "simulate",
            "--tissue",
            "spectrum",
            "--depth",
            "3mm",
            "--rate",
            "100mm/min",
            "--hold",
            "5s",
        ]
        + ["--json", "--out", out_csv, "--no-plot"]
    )
    assert code == 0
    assert '"model": "nonlinear-wiechert-spectrum"' in capsys.readouterr().out


def test_simulate_takes_its_parameters_on_the_command_line(tmp_path):
    """``simulate --model nonlinear-wiechert-spectrum --param ...``: k [N/m], kappa [1/m],
    tau [s]."""
    from tissuesim.curves import read_si_curve

    out = tmp_path / "f.csv"
    params = ["k0=4N/m", "kappa0=0.5/mm", "kappa=0.7/mm", "k1=30N/m", "k2=0N/m"]
    params += ["tau1=10ms", "tau2=1s"]
    args = ["simulate", "--model", "nonlinear-wiechert-spectrum"]
    args += [f"--param={p}" for p in params]
    args += ["--protocol", "ramp-hold", "--hold", "2s", "--out", str(out), "--no-plot"]
    assert main(args) == 0
    curve = read_si_curve(out)
    m = SpectrumWiechert(k0=4.0, kappa0=500.0, kappa=700.0, k=(30.0, 0.0), tau=(0.01, 1.0))
    assert np.array_equal(curve.f, simulate(m, protocols.from_samples(curve.t, curve.x)).force)


def test_a_map_mixes_it_with_a_buried_region():
    """A tissue map on a spectrum base: a surface region three times stiffer is the base's
    element times 3 at its nodes (to rounding); a buried one (the series mixing, which takes
    logarithms of the springs: a zero weight enters the network with 1e-15 of the total)
    lies between the two."""
    from tissuesim.tissue.maps import TissueMap
    from tissuesim.tissue.regions import Disc

    k = K.copy()
    k[0] = 0.0
    base = SpectrumWiechert(k0=4.0, kappa0=500.0, kappa=700.0, k=tuple(k), tau=tuple(TAU))
    base = base.scaled(2500.0)  # per m^2
    grid = GridSpec(8, 8, 0.02 / 8)
    centre = 27  # a node within 5 mm of the patch's centre
    plain = base.scaled(grid.cell_area).network()
    for depth, thickness in ((0.0, None), (0.002, 0.003)):
        region = Disc(stiffness_scale=3.0, radius=0.005, depth=depth, thickness=thickness)
        net = TissueMap(base, (region,)).network(grid)
        assert np.all(np.isfinite(net.k)) and net.k[0, centre] > 0
        if thickness is None:
            assert np.allclose(net.k[:, centre], 3.0 * plain.k[:, 0], rtol=1e-14, atol=0)
        else:
            assert np.all(net.k[1:, centre] > plain.k[1:, 0])
            assert np.all(net.k[1:, centre] < 3.0 * plain.k[1:, 0])
