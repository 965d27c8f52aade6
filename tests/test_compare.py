"""``tissuesim compare`` end to end: exit codes for CI, outputs, errors against numpy.

Measured data: tests/data/ecoflex-specimens (CC BY 4.0, Dawood et al. 2026; SOURCE.md):
three Ecoflex 00-30 and two Ecoflex 00-10 cylinders, 1963.5 mm^2 face. Bad inputs:
tests/test_contract.py's table.
"""

import json
import stat
from pathlib import Path

import numpy as np
import pytest

from tissuesim.cli import main
from tissuesim.curves import read_curve

DATA = Path(__file__).parent / "data" / "ecoflex-specimens"
BOUNDS = ["--rmse", "1%", "--max", "2%"]


def strict(text: str):
    """Parse JSON as a strict parser does: NaN and Infinity are errors."""

    def refuse(name):
        raise ValueError(f"not JSON: {name}")

    return json.loads(text, parse_constant=refuse)


@pytest.fixture
def ef30(tmp_path, capsys):
    """Ecoflex 00-30 specimen A1 fitted (one start) and saved as 'ef30' into the test's
    private library (conftest's TISSUESIM_LIBRARY); the fit's JSON report."""
    argv = [
        "fit",
        "--curve",
        str(DATA / "EF30_0T_A1.csv"),
        "--area",
        "1963.5mm2",
        "--starts",
        "1",
        "--save-tissue",
        "ef30",
        "--json",
    ]
    assert main(argv) == 0
    return strict(capsys.readouterr().out)


def compare(capsys, *argv) -> tuple[int, str, str]:
    code = main(["compare", "--tissue", "ef30", *argv])
    out, err = capsys.readouterr()
    return code, out, err


def test_the_same_grade_passes_and_the_other_fails(ef30, tmp_path, capsys):
    for name in ("EF30_0T_A2", "EF30_0T_A3"):  # held out: RMSE 0.48, 0.56 %; max 0.77, 1.14 %
        code, out, err = compare(capsys, "--curve", str(DATA / f"{name}.csv"), *BOUNDS)
        assert code == 0 and err == "", err
        assert out.startswith(f"ef30 on {name}.csv passed: RMSE ") and "% of peak" in out
    code, out, err = compare(capsys, "--curve", str(DATA / "EF10_0T_A1.csv"), *BOUNDS)
    assert code == 1  # 00-10 carries about half the force: RMSE 48.6 %, max 88 % of peak
    assert "FAILED" in out and err.count("\n") == 1
    assert "RMSE 48.6 % of peak exceeds 1 %; largest error 88 % of peak exceeds 2 %" in err
    # force bounds: the RMSE on A2 is 0.136 N
    assert compare(capsys, "--curve", str(DATA / "EF30_0T_A2.csv"), "--rmse", "150mN")[0] == 0
    assert compare(capsys, "--curve", str(DATA / "EF30_0T_A2.csv"), "--rmse", "120mN")[0] == 1
    # no bound: a report, exit 0 whatever the errors
    assert compare(capsys, "--curve", str(DATA / "EF10_0T_A1.csv"))[0] == 0


def test_errors_equal_numpy_on_the_written_csv(ef30, tmp_path, capsys):
    csv, png = tmp_path / "c.csv", tmp_path / "c.png"
    argv = [
        "--curve",
        str(DATA / "EF10_0T_A2.csv"),
        "--area",
        "1963.5mm2",
        "--csv",
        str(csv),
        "--plot",
        str(png),
        "--json",
        *BOUNDS,
    ]
    code, out, _ = compare(capsys, *argv)
    assert code == 1
    s = strict(out)
    with open(csv) as f:
        assert f.readline().strip() == "time_s,depth_m,measured_N,simulated_N,residual_N"
    t, x, meas, sim, res = np.loadtxt(csv, delimiter=",", skiprows=1, unpack=True)
    raw = read_curve(DATA / "EF10_0T_A2.csv")  # the file as read: the CSV keeps it
    assert np.array_equal(t, raw.t) and np.array_equal(x, raw.x) and np.array_equal(meas, raw.f)
    assert np.array_equal(res, sim - meas)
    peak = np.max(np.abs(meas))
    assert s["rmse_N"] == pytest.approx(np.sqrt(np.mean((sim - meas) ** 2)), rel=1e-12)
    assert s["max_error_N"] == pytest.approx(np.max(np.abs(sim - meas)), rel=1e-12)
    assert s["peak_force_N"] == peak and s["rmse_fraction_of_peak"] == pytest.approx(
        s["rmse_N"] / peak, rel=1e-12
    )
    i = int(np.argmax(np.abs(sim - meas)))
    assert s["worst_sample"] == {
        "index": i,
        "time_s": t[i],
        "depth_m": x[i],
        "measured_N": meas[i],
        "simulated_N": sim[i],
    }
    assert s["passed"] is False and len(s["exceeded"]) == 2 and s["area_m2"] == 1963.5e-6
    assert png.stat().st_size > 10_000


def test_a_fit_compared_with_its_own_curve_prints_the_fits_rmse(ef30, capsys):
    code, out, _ = compare(capsys, "--curve", str(DATA / "EF30_0T_A1.csv"), "--json")
    assert code == 0
    assert strict(out)["rmse_N"] == ef30["results"][0]["curves"][0]["rmse_N"]  # same bits


def test_the_depth_of_another_specimen_is_within_the_fitted_range(ef30, capsys):
    """EF10 A1 reaches 3.79662 mm, 8e-6 deeper than the 3.79659 mm EF30 A1 was fitted to:
    within the range's tolerance (library.RANGE_TOLERANCE), so it is compared, not refused."""
    code, _, err = compare(capsys, "--curve", str(DATA / "EF10_0T_A1.csv"), "--json")
    assert code == 0 and "beyond" not in err


def test_a_character_device_stays_a_device(ef30, capsys):
    null = Path("/dev/null")
    if not (null.exists() and stat.S_ISCHR(null.stat().st_mode)):
        pytest.skip("no /dev/null")
    code, _, _ = compare(capsys, "--curve", str(DATA / "EF30_0T_A2.csv"), "--csv", str(null))
    assert code == 0 and stat.S_ISCHR(null.stat().st_mode)


def test_no_csv_unless_asked(ef30, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert compare(capsys, "--curve", str(DATA / "EF30_0T_A2.csv"))[0] == 0
    assert not (tmp_path / "tissuesim-out").exists()
