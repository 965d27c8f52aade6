"""Readers of measured force curves (SI CSV and the testing-machine export)."""

from pathlib import Path

import numpy as np
import pytest

from tissuesim.curves import describe_curve, read_measured_curve, read_si_curve
from tissuesim.errors import DataFileError, ProtocolError
from tissuesim.outputs import write_csv

ECOFLEX = Path(__file__).parent / "data" / "ecoflex-compression-ramp" / "EF30_0T_A1.csv"


def test_reads_the_shared_ecoflex_ramp_in_si():
    curve = read_measured_curve(ECOFLEX)
    info = describe_curve(curve)
    assert info["rows"] == 1202
    assert info["duration_s"] == pytest.approx(120.021)
    assert info["sampling_rate_Hz"] == pytest.approx(10.0)
    assert info["peak_force_N"] == pytest.approx(744.31079)
    assert info["peak_depth_m"] == pytest.approx(20.00007e-3)  # SOURCE.md: ramp to 20 mm
    # 10 mm/min crosshead (SOURCE.md), in SI
    rate = np.polyfit(curve.t[10:-10], curve.x[10:-10], 1)[0]
    assert rate == pytest.approx(10e-3 / 60, rel=0.01)


def test_si_csv_round_trip(tmp_path):
    p = tmp_path / "c.csv"
    t = np.linspace(0, 1, 11)
    write_csv(p, {"time_s": t, "depth_m": 1e-3 * t, "force_N": 0.5 * t})
    c = read_si_curve(p)
    assert np.allclose(c.f, 0.5 * t) and describe_curve(c)["rows"] == 11


@pytest.mark.parametrize(
    ("content", "error", "message"),
    [
        (
            "meta\nTime (s),Load (N)\n0,1\n1,2\n",
            DataFileError,
            r"missing column 'Compression \(mm\)'",
        ),
        ("meta only\n", DataFileError, "no header"),
        ("Time (s),Compression (mm),Load (N)\n0,0,0\n1,x,2\n", DataFileError, "not a number"),
        ("Time (s),Compression (mm),Load (N)\n0,0,0\n0,1,2\n", ProtocolError, "increase"),
        ("Time (s),Compression (mm),Load (N)\n0,0,0\n1,nan,2\n", ProtocolError, "not finite"),
        ("Time (s),Compression (mm),Load (N)\n0,0,0\n", DataFileError, "at least 2"),
    ],
)
def test_bad_measured_files(tmp_path, content, error, message):
    p = tmp_path / "m.csv"
    p.write_text(content)
    with pytest.raises(error, match=message):
        read_measured_curve(p)
