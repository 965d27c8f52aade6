"""The command line: outputs and summaries (bad inputs: tests/test_contract.py)."""

import json
import math
from pathlib import Path

import numpy as np
import pytest

from tissuesim.cli import main
from tissuesim.curves import read_curve, read_si_curve
from tissuesim.outputs import dumps_json
from tissuesim.protocols import ramp_hold
from tissuesim.rheology import Wiechert
from tissuesim.rheology.closed_form import response


def test_simulate_defaults_write_csv_plot_and_summary(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert main(["simulate", "--hold", "5s", "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["tissue"] == "beef-liver-nonlinear" and summary["source"].startswith("Table 4.4")
    curve = read_si_curve(tmp_path / "tissuesim-out" / "simulate.csv")
    assert curve.f.max() == pytest.approx(summary["peak_force_N"], rel=1e-9)
    assert (tmp_path / "tissuesim-out" / "simulate.png").stat().st_size > 10_000
    assert curve.x.max() == pytest.approx(4e-3)


def test_simulate_model_with_params_matches_closed_form(tmp_path, capsys):
    out = tmp_path / "w.csv"
    values = ["k0=4.86N/m", "k1=57.81N/m", "k2=53.32N/m", "b1=9987Ns/m", "b2=10464Ns/m"]
    args = ["simulate", "--model", "wiechert", *[a for v in values for a in ("--param", v)]]
    args += [
        "--rate",
        "750mm/min",
        "--depth",
        "4mm",
        "--hold",
        "10s",
        "--out",
        str(out),
        "--no-plot",
    ]
    assert main(args) == 0
    curve = read_si_curve(out)
    model = Wiechert(k0=4.86, k1=57.81, k2=53.32, b1=9987, b2=10464)
    expected = response(model, ramp_hold(4e-3, 750e-3 / 60, 10.0, 1e-3))
    assert np.allclose(curve.f, expected, rtol=1e-8, atol=1e-12)


def test_specific_entry_uses_area(tmp_path, capsys):
    a, b = tmp_path / "a.csv", tmp_path / "b.csv"
    common = ["--hold", "1s", "--no-plot"]
    assert main(["simulate", "--tissue", "beef-liver-nonlinear", "--out", str(a), *common]) == 0
    assert (
        main(
            [
                "simulate",
                "--tissue",
                "beef-liver-nonlinear-specific",
                "--area",
                "400mm2",
                "--out",
                str(b),
                *common,
            ]
        )
        == 0
    )
    fa, fb = read_si_curve(a).f, read_si_curve(b).f
    assert np.allclose(fa, fb, rtol=2e-3)  # Table 4.6 is Table 4.4 / 4e-4 m^2 to print precision


def test_file_protocol(tmp_path, capsys):
    hist = tmp_path / "h.csv"
    hist.write_text("time_s,depth_m\n0,0\n1,2e-3\n3,2e-3\n")
    out = tmp_path / "o.csv"
    assert (
        main(
            ["simulate", "--protocol", "file", "--file", str(hist), "--out", str(out), "--no-plot"]
        )
        == 0
    )
    assert read_si_curve(out).t.size == 3


def test_tissues_json_lists_everything(capsys):
    assert main(["tissues", "--json"]) == 0
    listed = json.loads(capsys.readouterr().out)
    names = {e["name"] for e in listed}
    assert {"leong-liver", "beef-liver-nonlinear", "phase2-12"} <= names
    assert all(e["source"].startswith("Table") for e in listed)


@pytest.mark.parametrize(
    "content",
    [
        "time_s,depth_m\n0,0\n1,1e-3\n1,2e-3\n",  # non-monotonic time
        "time_s,depth_m\n0,0\n1,abc\n",  # non-numeric
        "time_s,depth_m\n0,0\n1,nan\n",  # NaN
        "",  # empty
        "time,depth\n0,0\n1,1\n",  # wrong columns
    ],
)
def test_bad_history_files(content, tmp_path, capsys):
    p = tmp_path / "h.csv"
    p.write_text(content)
    out = tmp_path / "o.csv"
    assert main(["simulate", "--protocol", "file", "--file", str(p), "--out", str(out)]) == 2
    assert capsys.readouterr().err.count("\n") == 1 and not out.exists()


def test_cycle_hold_is_a_dwell_at_depth(tmp_path, capsys):
    out = tmp_path / "c.csv"
    argv = [
        "simulate",
        "--protocol",
        "cycle",
        "--cycles",
        "2",
        "--rate",
        "240mm/min",
        "--hold",
        "0.5s",
        "--dt",
        "10ms",
        "--out",
        str(out),
        "--no-plot",
        "--json",
    ]
    assert main(argv) == 0
    summary = json.loads(capsys.readouterr().out)
    # 2 x (1 s down, 0.5 s held, 1 s up) + 0.5 s at rest
    assert summary["duration_s"] == pytest.approx(5.5)
    curve = read_si_curve(out)
    held = curve.x >= 4e-3 - 1e-12
    assert held.sum() == 2 * 51  # 0.5 s at 10 ms, both ends included, twice


def test_param_overrides_an_explicit_tissue_and_says_so(tmp_path, capsys):
    out = tmp_path / "o.csv"
    argv = [
        "simulate",
        "--tissue",
        "beef-liver-linear",
        "--param",
        "k0=9.72N/m",
        "--hold",
        "1s",
        "--out",
        str(out),
        "--no-plot",
        "--json",
    ]
    assert main(argv) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["params"]["k0"] == 9.72 and summary["overridden_params"] == ["k0"]
    assert "k0 set on the command line" in summary["source"]
    # only k0 changed: the force rises by the extra spring alone, dk0 * x
    base = tmp_path / "b.csv"
    assert (
        main(
            [
                "simulate",
                "--tissue",
                "beef-liver-linear",
                "--hold",
                "1s",
                "--out",
                str(base),
                "--no-plot",
            ]
        )
        == 0
    )
    df = read_si_curve(out).f - read_si_curve(base).f
    x = read_si_curve(base).x
    assert np.allclose(df, (9.72 - 4.86) * x, rtol=1e-9, atol=1e-12)


# ------------------------------------------- testing-machine exports, strict JSON
ECOFLEX = Path(__file__).parent / "data" / "ecoflex-specimens"  # CC BY 4.0, see SOURCE.md


def strict(text: str):
    """Parse JSON as a strict parser does (JavaScript, Go, serde_json): NaN and Infinity
    are errors, not numbers."""

    def refuse(name):
        raise ValueError(f"not JSON: {name}")

    return json.loads(text, parse_constant=refuse)


def test_simulate_reads_the_depth_history_of_a_testing_machine_export(tmp_path, capsys):
    """The export 'fit --curve' reads (metadata lines, Time (s), Compression (mm), Load (N))
    is a depth history too: its times and depths, converted to SI, are simulated."""
    out = tmp_path / "o.csv"
    export = ECOFLEX / "EF30_0T_A2.csv"
    argv = [
        "simulate",
        "--tissue",
        "beef-liver-nonlinear",
        "--protocol",
        "file",
        "--file",
        str(export),
        "--out",
        str(out),
        "--no-plot",
    ]
    assert main(argv) == 0
    sim, meas = read_si_curve(out), read_curve(export)
    assert np.array_equal(sim.t, meas.t) and np.array_equal(sim.x, meas.x)  # 58 rows, 3.8 mm
    # without its force column it is still a depth history
    lines = export.read_text().splitlines()
    cut = tmp_path / "depth-only.csv"
    cut.write_text("\n".join(lines[:7] + [",".join(r.split(",")[:2]) for r in lines[7:]]) + "\n")
    assert main([*argv[:6], str(cut), "--out", str(out), "--no-plot"]) == 0
    assert np.array_equal(read_si_curve(out).x, meas.x)


def test_json_helper_writes_null_for_what_json_cannot_hold():
    obj = {
        "a": math.inf,
        "b": [np.float64("nan"), np.int64(3)],
        "c": np.array([1.0, -math.inf]),
        "d": (np.bool_(True), 0.5),
    }
    assert strict(dumps_json(obj)) == {
        "a": None,
        "b": [None, 3],
        "c": [1.0, None],
        "d": [True, 0.5],
    }


@pytest.mark.parametrize(
    "argv",
    [
        ["simulate", "--hold", "1s", "--dt", "10ms", "--no-plot", "--out", "s.csv"],
        # Kelvin on the 3.8 mm ramp: every parameter on a flat direction, standard errors
        # infinite (written as Infinity before)
        [
            "fit",
            "--model",
            "kelvin",
            "--curve",
            str(ECOFLEX / "EF30_0T_A1.csv"),
            "--starts",
            "1",
            "--area",
            "1963.5mm2",
        ],
        [
            "fit",
            "--model",
            "kelvin",
            "--curve",
            str(ECOFLEX / "EF30_0T_A1.csv"),
            "--starts",
            "1",
            "--posterior",
            "--steps",
            "20",
        ],
        [
            "compare",
            "--tissue",
            "beef-liver-nonlinear",
            "--curve",
            str(ECOFLEX / "EF30_0T_A2.csv"),
            "--rmse",
            "1%",
        ],
    ],
    ids=["simulate", "fit", "fit-posterior", "compare"],
)
def test_every_json_output_is_strict_json(argv, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    code = main([*argv, "--json"])
    assert code in (0, 1)  # compare: 1, the liver is not the silicone
    report = strict(capsys.readouterr().out)
    if argv[0] == "fit":
        res = report["results"][0]
        # a missing value is null, and the reason stands beside it
        assert (
            set(res["std_errors_missing"])
            == {n for n, v in res["std_errors"].items() if v is None}
            == {"k0", "k1", "b1"}
        )
        assert "flat" in res["std_errors_missing"]["k0"]
        assert res["param_units"] == {"k0": "N/m", "k1": "N/m", "b1": "Ns/m"}
