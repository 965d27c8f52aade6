"""Undetermined parameters: the fit says which curve would pin them."""

import json

import numpy as np

from tissuesim import fit, protocols
from tissuesim.cli import main
from tissuesim.fit.pinning import data_scales, hint, hints
from tissuesim.outputs import write_csv
from tissuesim.rheology import NonlinearWiechertN
from tissuesim.synthetic import sampled_curve

RELAX = protocols.ramp_hold(3e-3, 6e-3, 20.0, 1e-3)  # 0.5 s ramp, 20 s hold
SCALES = {"hold_s": 20.0, "record_s": 20.5, "dt_s": 0.02, "depth_m": 3e-3}


def test_a_branch_slower_than_the_record_asks_for_a_longer_hold():
    values = {"k0": 10.0, "k1": 5.0, "b1": 5.0 * 400.0}  # tau1 = 400 s against 20.5 s
    line = hint("k1", values, SCALES)
    assert "time constant of branch 1 (400 s" in line
    assert "a hold of 2e+03 s would pin it" in line  # 5 tau: relaxed to 0.7 %


def test_a_branch_faster_than_the_sampling_asks_for_finer_samples():
    line = hint("b2", {"k2": 100.0, "b2": 1.0}, SCALES)  # tau2 = 10 ms, samples 20 ms
    assert "shorter than the sampling (0.02 s)" in line


def test_qlv_terms_and_exponents_have_their_own_scales():
    assert "term 2 (300 s" in hint("g2", {"g2": 0.1, "tau2": 300.0}, SCALES)
    line = hint("kappa1", {"kappa1": 30.0}, SCALES)  # 30 /m x 3 mm = 0.09: nearly linear
    assert "an indentation to 33.3 mm would pin it" in line
    assert "show no stiffening" in hint("kappa1", {"kappa1": 1.0}, SCALES)  # 0.003
    assert "fit fewer branches" in hint("k1", {"k1": 1.0, "b1": 1e-9}, SCALES)  # tau 1 ns


def test_data_scales_of_a_prepared_curve():
    c = fit.prepare(
        sampled_curve(
            NonlinearWiechertN(10.0, 0.0, (5.0,), (5.0,), (0.0,)),
            RELAX,
            50.0,
            0.0,
            np.random.default_rng(0),
        )
    )
    s = data_scales([c])
    assert s["hold_s"] == np.float64(20.0) and s["depth_m"] == 3e-3
    assert abs(s["dt_s"] - 0.02) < 1e-12 and abs(s["record_s"] - 20.5) < 1e-12
    assert hints([], {}, [c]) == {}


def test_fit_warns_for_every_undetermined_parameter_with_what_would_pin_it(tmp_path, capsys):
    """A 3-branch fit to a 20 s hold of a linear 1-branch truth: the spare branches and the
    exponents are undetermined, and the warning says for each what would pin it."""
    truth = NonlinearWiechertN(k0=20.0, kappa0=0.0, k=(10.0,), b=(10.0,), kappa=(0.0,))
    c = sampled_curve(truth, RELAX, 50.0, 1e-4, np.random.default_rng(3))
    path = tmp_path / "c.csv"
    write_csv(path, {"time_s": c.t, "depth_m": c.x, "force_N": c.f})
    args = [*"fit --model nonlinear-wiechert-n --json --starts 1".split(), "--curve", str(path)]
    assert main(args) == 0
    out = capsys.readouterr()
    res = json.loads(out.out)["results"][0]
    assert res["undetermined"] and set(res["undetermined_hints"]) == set(res["undetermined"])
    for name, line in res["undetermined_hints"].items():
        assert f"tissuesim fit: warning: {line}" in out.err
        assert line.startswith(f"{name} undetermined: ") and (
            "pin it" in line or "separate them" in line
        )


def test_model_selection_ranks_by_the_worst_left_out_curve():
    """A has the lower mean left-out error, B the lower worst: B ranks first."""
    from tissuesim.fit.validation import LeftOut, Validation, rank

    def validation(name, errors):
        left = [LeftOut(f"c{i}", e, e, 2 * e, {}) for i, e in enumerate(errors)]
        return Validation(model=name, left_out=left)

    a, b = validation("a", (0.001, 0.001, 0.05)), validation("b", (0.02, 0.02, 0.02))
    assert a.predictive_error < b.predictive_error
    assert [v.model for v in rank([a, b])] == ["b", "a"]
