"""fit's posterior, validation and weighting options end to end (the command line)."""

import json
from pathlib import Path

import pytest

from tissuesim import library
from tissuesim.cli import main

DATA = Path(__file__).parent / "data" / "synthetic-multirate"
ECOFLEX = Path(__file__).parent / "data" / "ecoflex-compression-ramp" / "EF30_0T_A1.csv"


def test_posterior_validation_corner_and_saved_intervals(tmp_path, capsys):
    corner = tmp_path / "corner.png"
    argv = [
        "fit",
        "--model",
        "kelvin",
        "--curve",
        str(DATA / "ramp-hold-30mm-min.csv"),
        "--curve",
        str(DATA / "ramp-hold-300mm-min.csv"),
        "--posterior",
        "--steps",
        "120",
        "--corner",
        str(corner),
        "--validate",
        "loo",
        "--save-tissue",
        "kelvin-post",
        "--json",
    ]
    assert main(argv) == 0
    report = json.loads(capsys.readouterr().out)
    post = report["results"][0]["posterior"]
    assert post["walkers"] == 16 and post["steps"] == 120 and post["prior"] == "log-uniform"
    assert set(post["credible_95"]) == {"k0", "k1", "b1"}
    assert [v["model"] for v in report["validation"]] == ["kelvin"]
    assert len(report["validation"][0]["left_out"]) == 2
    assert corner.stat().st_size > 0
    saved = library.get("kelvin-post").credible_intervals()
    assert saved == {k: tuple(v) for k, v in post["credible_95"].items()}
    assert all(0 < lo < hi for lo, hi in saved.values())


def test_height_reports_the_small_strain_modulus_error(capsys):
    """Ecoflex 00-30 (CC BY 4.0), a 30 mm high cylinder: the modulus over 0.5-5 % strain."""
    argv = [
        "fit",
        "--model",
        "kelvin",
        "--curve",
        str(ECOFLEX),
        "--height",
        "30mm",
        "--weighting",
        "log",
        "--starts",
        "1",
        "--json",
    ]
    assert main(argv) == 0
    res = json.loads(capsys.readouterr().out)["results"][0]
    c = res["curves"][0]
    assert res["weighting"] == "log"
    # the data's own slope over 0.15-1.5 mm: 7.06 kN/m, 108 kPa on the 1963.5 mm2 face
    assert c["small_strain_modulus_N_per_m"] * 0.03 / 1963.5e-6 == pytest.approx(108e3, rel=0.02)
    assert c["small_strain_modulus_error"] is not None


def _rows(lines: list[str], first: str) -> dict[str, list[str]]:
    """The table under the header line starting with ``first`` (2-space indent, columns
    3 spaces apart): parameter -> its cells."""
    i = next(j for j, line in enumerate(lines) if line.strip().startswith(first))
    out = {}
    for line in lines[i + 1 :]:
        if not line.startswith("  "):
            break
        cells = [c.strip() for c in line.strip().split("   ") if c.strip()]
        out[cells[0]] = cells[1:]
    return out


def test_the_text_report_gives_every_parameter_with_unit_error_and_specific_value(capsys):
    argv = [
        "fit",
        "--model",
        "kelvin",
        "--curve",
        str(DATA / "ramp-hold-30mm-min.csv"),
        "--curve",
        str(DATA / "ramp-hold-300mm-min.csv"),
        "--area",
        "400mm2",
        "--posterior",
        "--steps",
        "60",
    ]
    assert main(argv) == 0
    text = capsys.readouterr().out.splitlines()
    assert main([*argv, "--json"]) == 0  # the same seeded run: the same numbers
    res = json.loads(capsys.readouterr().out)["results"][0]
    units = {"k0": "N/m", "k1": "N/m", "b1": "Ns/m"}
    table = _rows(text, "parameter   estimate")
    assert set(table) == set(units)
    for n, (estimate, error, specific) in table.items():
        value, unit = estimate.split(" ")
        assert unit == units[n] and float(value) == pytest.approx(res["params"][n], rel=5e-6)
        se, se_unit = error.removeprefix("+/- ").split(" (")[0].split(" ")
        assert se_unit == units[n]
        assert float(se) == pytest.approx(res["std_errors"][n], rel=5e-3)  # printed to 3 digits
        value, unit = specific.split(" ")
        assert unit == units[n] + "/m^2"  # Eq. 4.10: per m^2 of the face
        assert float(value) == pytest.approx(res["params"][n] / 400e-6, rel=5e-6)
    post = _rows(text, "parameter   median")
    ps = res["posterior"]
    for n, cells in post.items():
        median, unit = cells[0].split(" ")
        assert unit == units[n] and float(median) == pytest.approx(ps["median"][n], rel=5e-4)
        lo, hi = cells[1].split("]")[0].strip("[").split(", ")
        assert [float(lo), float(hi)] == pytest.approx(ps["credible_95"][n], rel=5e-4)
        assert cells[1].split("] ")[1].startswith(units[n])
        assert cells[2].endswith(units[n] + "/m^2")
