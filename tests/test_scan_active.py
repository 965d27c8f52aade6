"""``tissuesim scan --mode active``: a palpation strategy's presses as a scan (the Python job
and the command), its CSV of presses, its summary, its refusals and its outputs; and the
presses every scan's summary reports.

The run: the default strategy (``gp-levelset``) with a budget of 12 presses on the shipped map
``liver-metastasis`` (a 4 mm disc, 8.2x, at (2.5, -1.5) mm on the surface), the scan's
own press (750 mm/min) held 0.1 s; about 15 s of wall time per run.
"""

import json
import math
import stat
import tempfile
from pathlib import Path

import numpy as np
import pytest

from tissuesim.cli import main
from tissuesim.errors import OptionError
from tissuesim.jobs.scan import ScanningJob
from tissuesim.jobs.tissue import Tissue
from tissuesim.outputs import write_csv

ACTIVE = ["scan", "--mode", "active", "--tissue-map", "liver-metastasis", "--hold", "0.1s"]
UNTIMED = ("wall_time_s", "csv", "trace", "plot", "rerun")


@pytest.fixture(scope="module")
def run():
    """The Python job's run, once for the module."""
    job = ScanningJob(Tissue.from_map("liver-metastasis"), mode="active", budget=12, hold=0.1)
    assert job.check() == []  # the scan's press at 750 mm/min: in the measured range
    return job.run()


def _read_csv(path: Path) -> dict:
    lines = path.read_text().splitlines()
    names = lines[0].split(",")
    rows = [line.split(",") for line in lines[1:]]
    return {n: [r[i] for r in rows] for i, n in enumerate(names)}


def test_the_active_job_finds_the_metastasis_and_lists_its_presses(run):
    """The fitted centre is within 0.2 mm of the disc's (achieved 0.018 mm; the benchmark's
    mean on the 4 mm discs, 30 presses: 0.06 mm), its area within 25 % (achieved +4 %),
    and its depth, on the surface, below 1 mm (achieved 0.29 +- 0.29 mm)."""
    s, table = run.summary(), run.table()
    assert s["mode"] == "active" and s["arm"] == "mocap" and s["strategy"] == "gp-levelset"
    assert s["budget"] == 12 and s["presses"] == 12  # the 3 x 3 design and 3 more
    kind = list(table["kind"])
    assert kind.count("map") == s["presses"] and kind.count("depth") == s["depth_presses"]
    assert kind == ["map"] * s["presses"] + ["depth"] * s["depth_presses"]
    assert s["found"] and len(s["inclusions"]) == 1 and s["depth_presses"] == 2
    (truth,) = s["ground_truth"]
    assert truth["region"] == "metastasis"
    assert truth["localisation_error_m"] <= 0.2e-3
    assert abs(truth["area_error_fraction"]) <= 0.25
    inc = s["inclusions"][0]
    error = math.dist(inc["centre_m"], (2.5e-3, -1.5e-3))
    assert error == pytest.approx(truth["localisation_error_m"], rel=1e-12)
    assert inc["depth_m"] < 1e-3 and inc["depth_interval_m"][0] <= inc["depth_m"]
    on_map = table["kind"] == "map"
    assert np.abs(table["x_m"][on_map]).max() <= 6e-3 and np.abs(table["y_m"]).max() <= 6e-3
    assert np.all(table["depth_m"][on_map] == 3e-3)
    assert sorted(table["depth_m"][~on_map]) == [2e-3, 3e-3]
    assert np.allclose(table["x_m"][~on_map], inc["centre_m"][0])  # pressed at its centre
    assert s["simulated_time_s"] > table["duration_s"].sum() and s["travel_m"] > 0


def test_the_command_runs_the_job_and_writes_its_presses(run, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    argv = [*ACTIVE, "--budget", "12", "--out", "a.csv", "--plot", "a.png", "--json"]
    assert main(argv) == 0
    printed = json.loads(capsys.readouterr().out)
    api = json.loads(json.dumps(run.summary()))
    assert {k: v for k, v in printed.items() if k not in UNTIMED} == {
        k: v for k, v in api.items() if k not in UNTIMED
    }
    assert (printed["csv"], printed["plot"], printed["trace"], printed["rerun"]) == (
        "a.csv",
        "a.png",
        None,
        "off",
    )
    csv = _read_csv(tmp_path / "a.csv")
    assert list(csv) == [
        "x_m",
        "y_m",
        "depth_m",
        "stiffness_N_per_m",
        "stiffness_se_N_per_m",
        "duration_s",
        "kind",
    ]
    assert csv["kind"].count("map") == printed["presses"]
    assert csv["kind"].count("depth") == printed["depth_presses"]
    assert [float(v) for v in csv["stiffness_N_per_m"]] == list(run.table()["stiffness_N_per_m"])
    assert (tmp_path / "a.png").stat().st_size > 0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.csv", "a.png"]


def test_a_uniform_tissue_shows_no_inclusion():
    """The default tissue, uniform: three presses of the design find nothing, and there is
    no truth to score against."""
    s = ScanningJob(mode="active", budget=3, hold=0.1).run().summary()
    assert s["presses"] == 3 and not s["found"] and s["inclusions"] == []
    assert s["depth_presses"] == 0 and s["ground_truth"] is None


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--points", "3"], "--points: for a raster or sliding scan"),
        (["--spacing", "2mm"], "--spacing: for a raster or sliding scan"),
        (["--speed", "5mm/s"], "--speed"),
        (["--fit", "kelvin-voigt"], "--fit"),
        (["--threshold", "4"], "--threshold"),
        (["--arm", "psm"], "--arm psm: an active scan presses with the kinematic indenter"),
        (["--indenter", "flat"], "--indenter flat"),
        (["--target-force", "4mN"], "--target-force: an active scan presses to a depth"),
        (["--indenter-size", "2mm", "--depth", "2mm"], "--indenter-size"),
        (["--depth", "3.5mm"], "beyond its radius"),
        (["--cell", "1mm"], "--cell"),
        (["--grid", "2"], "at least 4 x 4 nodes"),
        (["--budget", "0"], "budget of at least 1"),
        (["--strategy", "zigzag"], "invalid choice"),
        (["--rerun", "save:r.rrd"], "--rerun: an active scan keeps no recording"),
        (["--trace", "t.csv"], "--trace: an active scan"),
        (["--rate", "100mm/s"], "use --force"),
        (["--out", "folder"], "is a folder"),
    ],
    ids=lambda v: " ".join(v) if isinstance(v, list) else "",
)
def test_a_bad_active_scan_exits_2_with_one_line_and_writes_nothing(
    extra, message, tmp_path, capsys, monkeypatch
):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "folder").mkdir()
    assert main([*ACTIVE, *extra]) == 2
    out, err = capsys.readouterr()
    assert err.count("\n") == 1 and message in err and out == "", err
    assert [p.name for p in tmp_path.iterdir()] == ["folder"]
    assert list((tmp_path / "folder").iterdir()) == []


@pytest.mark.parametrize("mode", ["raster", "sliding"])
def test_the_other_scans_refuse_the_active_options(mode, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    argv = ["scan", "--mode", mode, "--arm", "mocap", "--strategy", "random", "--budget", "5"]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--strategy and --budget: for an active scan only" in err
    assert list(tmp_path.iterdir()) == []


def test_the_job_names_the_known_strategies():
    with pytest.raises(OptionError, match=r"unknown strategy 'zigzag' \(known: raster, random"):
        ScanningJob(mode="active", strategy="zigzag")


def test_an_active_scan_writes_into_a_device_in_place(tmp_path, capsys, monkeypatch):
    """``/dev/null`` as the CSV and the plot: written in place (never renamed over), as
    the other modes do; no default folder, no temporary left behind."""
    monkeypatch.chdir(tmp_path)
    (tmp_path / "tmp").mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path / "tmp"))
    argv = [*ACTIVE, "--budget", "1", "--out", "/dev/null", "--plot", "/dev/null", "--json"]
    assert main(argv) == 0
    s = json.loads(capsys.readouterr().out)
    assert s["presses"] == 1 and not s["found"] and s["csv"] == "/dev/null"
    assert stat.S_ISCHR(Path("/dev/null").lstat().st_mode)
    assert [p.name for p in tmp_path.iterdir()] == ["tmp"]
    assert list((tmp_path / "tmp").iterdir()) == []


@pytest.mark.parametrize(
    ("mode", "cols", "rows", "presses"), [("raster", 2, 2, 4), ("sliding", 3, 1, 1)]
)
def test_every_scan_reports_its_presses(mode, cols, rows, presses):
    """A raster presses at each of its points; a sliding scan once (it shifts between
    rows in contact), whatever its map's samples."""
    job = ScanningJob(
        arm="mocap", nodes=8, mode=mode, cols=cols, rows=rows, spacing=3e-3, hold=0.05, sensor="off"
    )
    s = job.run().summary()
    assert s["presses"] == presses and s["map"]["points"] == cols * rows


def test_a_csv_column_of_strings_is_written_as_it_is(tmp_path):
    write_csv(tmp_path / "k.csv", {"x_m": [0.1, 2.0], "kind": np.array(["map", "depth"])})
    assert (tmp_path / "k.csv").read_text() == "x_m,kind\n0.10000000000000001,map\n2,depth\n"
    with pytest.raises(ValueError, match="comma"):
        write_csv(tmp_path / "bad.csv", {"kind": np.array(["a,b"])})
    assert not (tmp_path / "bad.csv").exists()


@pytest.mark.parametrize("option", ["--out", "--plot"])
def test_an_output_that_is_a_folder_is_refused_as_in_the_other_modes(
    option, tmp_path, capsys, monkeypatch
):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "folder").mkdir()
    said = []
    for mode in ("raster", "sliding", "active"):
        assert main(["scan", "--mode", mode, "--arm", "mocap", option, "folder"]) == 2
        said.append(capsys.readouterr().err)
    assert said[0].count("\n") == 1 and "folder: is a folder" in said[0]
    assert said == [said[0]] * 3
    assert [p.name for p in tmp_path.iterdir()] == ["folder"]
