"""The jobs (tissuesim.jobs) own the rules the commands used to: a Python user gets the same
refusals, warnings and summary as ``tissuesim palpate`` / ``tissuesim scan --json``."""

import json
import os
import subprocess
import sys

import numpy as np
import pytest

import tissuesim
from tissuesim import library
from tissuesim.cli import main
from tissuesim.errors import LibraryError, OptionError, ParameterError, ProtocolError, ValidityError
from tissuesim.jobs.palpate import PalpationJob
from tissuesim.jobs.protocol import Protocol
from tissuesim.jobs.scan import ScanningJob
from tissuesim.jobs.tissue import Tissue
from tissuesim.outputs import dumps_json

SHORT = Protocol("ramp-hold", depth=2e-3, rate=750e-3 / 60, hold=0.1)  # [m, m/s, s]
SMALL = dict(arm="mocap", nodes=4)
TIMING = ("wall_time_s", "us_per_step", "real_time_factor")
"""Summary fields that differ from run to run (the machine's timing)."""


def _cli_json(capsys, monkeypatch, tmp_path, argv) -> dict:
    monkeypatch.chdir(tmp_path)
    assert main([*argv, "--json", "--rerun", "off", "--no-plot"]) == 0
    return json.loads(capsys.readouterr().out)


def _untimed(summary: dict) -> dict:
    return {k: v for k, v in summary.items() if k not in TIMING}


# ------------------------------------------------------------------ the tissue
def test_a_lumped_entry_is_made_specific_over_its_reference_area():
    entry = library.get("beef-liver-nonlinear")  # Table 4.4, lumped on 400 mm^2
    assert entry.kind == "lumped" and entry.area_m2 == 4e-4
    tissue = Tissue.from_entry("beef-liver-nonlinear")
    lumped = entry.model_params()
    assert tissue.params.as_dict() == entry.specific_params().as_dict()
    assert tissue.params.as_dict()["k0"] == pytest.approx(lumped.as_dict()["k0"] / 4e-4, rel=1e-15)
    assert Tissue.lumped(lumped, 4e-4).params.as_dict() == tissue.params.as_dict()
    assert tissue.entries == (entry,)


def test_a_lumped_entry_without_a_reference_area_is_refused():
    with pytest.raises(ParameterError, match="no reference area"):
        PalpationJob("phase2-2", SHORT, **SMALL)
    with pytest.raises(ParameterError, match="no reference area"):
        Tissue.from_entry(library.get("phase1-A-silicone-0oil"))


def test_bare_parameters_are_refused_until_they_say_what_they_are():
    specific = library.get("beef-liver-nonlinear-specific").specific_params()
    with pytest.raises(ParameterError, match=r"Tissue.specific\(params\)"):
        PalpationJob(specific, SHORT, **SMALL)
    job = PalpationJob(Tissue.specific(specific), SHORT, **SMALL)
    assert job.tissue.params is specific and job.tissue.entries == ()
    with pytest.raises(ParameterError, match="area_m2"):
        Tissue.lumped(specific, 0.0)


def test_an_unusable_entry_is_refused_unless_forced():
    with pytest.raises(LibraryError, match="unusable"):
        PalpationJob("phase1-E-chicken-liver", SHORT, **SMALL)
    with pytest.raises(ParameterError, match="no reference area"):  # forced, still no area
        Tissue.from_entry("phase1-E-chicken-liver", force=True)


# -------------------------------------------------------------- palpate: checks
@pytest.mark.parametrize(
    ("kw", "error", "message"),
    [
        (dict(nodes=0), ParameterError, "1..256"),
        (dict(coupling="membrane"), OptionError, "needs --lateral"),
        (dict(lateral=20.0, coupling="columns"), OptionError, "no effect on columns"),
        (dict(poisson=0.4), OptionError, "no effect on columns"),
        (dict(coupling="layer", poisson=0.7), ParameterError, "poisson"),
        (dict(thickness=10e-3), OptionError, "needs --coupling layer"),
        (dict(thickness=-1e-3), ParameterError, "thickness"),
        (dict(at=(30e-3, 0.0)), ParameterError, "off the 20 mm patch"),
    ],
)
def test_a_palpation_job_refuses_what_the_command_refuses(kw, error, message):
    with pytest.raises(error, match=message):
        PalpationJob("beef-liver-nonlinear-specific", SHORT, **{**SMALL, **kw})


def test_a_palpation_outside_the_measured_range_is_refused_or_warned_when_forced():
    deep = PalpationJob(protocol=Protocol("ramp-hold", 6e-3, 100e-3 / 60, 0.1), **SMALL)
    with pytest.raises(ValidityError, match="use --force"):
        deep.check()
    warnings = deep.check(force=True)
    assert len(warnings) == 1 and "depth 6 mm is beyond the 4 mm measured" in warnings[0]
    assert PalpationJob(protocol=SHORT, **SMALL).check() == []


@pytest.mark.parametrize(
    ("kw", "message"),
    [
        (dict(protocol=Protocol("ramp-hold", 25e-3, 100e-3 / 60, 0.1)), "thickness"),
        (dict(protocol=Protocol("ramp-hold", 2e-3, 100e-3 / 60, 3000.0)), "samples"),
    ],
)
def test_a_palpation_beyond_the_budgets_is_refused_even_when_forced(kw, message):
    with pytest.raises(ValidityError, match=message):
        PalpationJob(**{**SMALL, **kw}).check(force=True)


def test_a_recording_beyond_the_surface_budget_is_refused():
    """2001 frames of 256 x 256 nodes: 1.3e8 node depths, beyond the 3e7 kept; every 10th
    frame: 1.3e7, within."""
    ramp = Protocol("ramp", 2e-3, 1e-3)  # 2 s
    with pytest.raises(ValidityError, match="surface frames"):
        PalpationJob(protocol=ramp, arm="mocap", nodes=256, frames_every=1).check()
    assert PalpationJob(protocol=ramp, arm="mocap", nodes=256, frames_every=10).check() == []


def test_a_protocol_is_validated_on_construction():
    with pytest.raises(ProtocolError, match="rate"):
        Protocol("ramp-hold", 2e-3)
    with pytest.raises(ProtocolError, match="unknown protocol"):
        Protocol("zigzag", 2e-3, 1e-3)


# ------------------------------------------------------------- palpate: summary
def test_the_palpation_summary_is_what_the_command_prints(capsys, monkeypatch, tmp_path):
    argv = [
        "palpate",
        "--arm",
        "mocap",
        "--grid",
        "4",
        "--depth",
        "2mm",
        "--rate",
        "750mm/min",
        "--hold",
        "0.1s",
        "--out",
        "p.csv",
    ]
    printed = _cli_json(capsys, monkeypatch, tmp_path, argv)
    result = PalpationJob(protocol=SHORT, **SMALL).run()
    api = json.loads(dumps_json(result.summary({"csv": "p.csv"})))
    assert _untimed(api) == _untimed(printed)
    assert set(api) == set(printed)
    assert result.metadata()["grid"] == "4 x 4 nodes, cell 5 mm, columns"


def test_a_forced_palpation_reports_its_range_in_the_summary(capsys, monkeypatch, tmp_path):
    argv = [
        "palpate",
        "--arm",
        "mocap",
        "--grid",
        "2",
        "--depth",
        "5mm",
        "--rate",
        "750mm/min",
        "--hold",
        "0.1s",
        "--force",
        "--out",
        "p.csv",
    ]
    printed = _cli_json(capsys, monkeypatch, tmp_path, argv)
    job = PalpationJob(protocol=Protocol("ramp-hold", 5e-3, 750e-3 / 60, 0.1), arm="mocap", nodes=2)
    summary = job.run(force=True).summary({"csv": "p.csv"})
    assert summary["outside_measured_range"] == printed["outside_measured_range"] != []
    assert _untimed(json.loads(dumps_json(summary))) == _untimed(printed)


@pytest.mark.parametrize("scale", [1.0, -1.23e-3], ids=["newtons", "wide-tick-labels"])
def test_the_main_job_s_figure_is_laid_out_and_drawn_once(scale, tmp_path, monkeypatch):
    """Constrained layout, applied once, and one draw (savefig drew the figure twice, each
    time laying it out and placing the "best" legends again): the panels fill the figure
    (the default margins leave 12.5 % on the left) and every text is inside it, however
    wide the tick labels."""
    from matplotlib.figure import Figure

    from tissuesim.plotting import plot_force_curves

    draws = []
    draw = Figure.draw
    monkeypatch.setattr(Figure, "draw", lambda fig, r: (draws.append(fig), draw(fig, r))[1])
    t = np.linspace(0.0, 12.4, 12401)
    x = np.minimum(t, 2.4) * 100e-3 / 60
    f = scale * np.where(t < 2.4, (x / 4e-3) ** 4, 0.5 + 0.5 * np.exp(2.4 - t))
    curves = {"tissue reaction": f, "contact": f, "arm F/T": f}
    plot_force_curves(tmp_path / "p.png", t, x, curves, title="a tissue: psm, flat, 32x32 nodes")
    assert (tmp_path / "p.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    (fig,) = set(draws)
    assert len(draws) == 1
    boxes = [ax.get_position() for ax in fig.axes]
    # achieved 0.05 to 0.07 (left) and 0.99 (right) of the width with these labels
    assert min(b.x0 for b in boxes) < 0.1 and max(b.x1 for b in boxes) > 0.95
    renderer = fig.canvas.get_renderer()
    # each panel with its tick labels, axis labels and legend, and the title, in the figure
    for box in [ax.get_tightbbox(renderer) for ax in fig.axes] + [
        fig._suptitle.get_window_extent(renderer)
    ]:
        assert box.x0 >= 0 and box.y0 >= 0 and box.x1 <= fig.bbox.x1 and box.y1 <= fig.bbox.y1


def test_the_layer_warns_after_the_run_in_the_result():
    """The layer's local strain under a small sphere exceeds the liver's measured strain."""
    job = PalpationJob(
        protocol=Protocol("ramp-hold", 3e-3, 750e-3 / 60, 0.0),
        arm="mocap",
        indenter=tissuesim.Indenter("sphere", 2e-3),
        nodes=16,
        coupling="layer",
    )
    result = job.run()
    assert any("local strain" in w for w in result.warnings), result.warnings
    assert result.summary()["warnings"] == result.warnings


# ------------------------------------------------------------------------ scan
@pytest.mark.parametrize(
    ("kw", "error", "message"),
    [
        (dict(depth=2e-3, force=4e-3), OptionError, "not both"),
        (dict(max_depth=3e-3), OptionError, "--target-force scan only"),
        (dict(speed=5e-3), OptionError, "sliding scan only"),
        (dict(cols=20, rows=20), ProtocolError, "beyond"),
        (dict(fit="nonsense"), tissuesim.TissueSimError, "nonsense"),
        (dict(tissue="phase2-2"), ParameterError, "no reference area"),
    ],
)
def test_a_scan_job_refuses_what_the_command_refuses(kw, error, message):
    with pytest.raises(error, match=message):
        ScanningJob(**{"arm": "mocap", "nodes": 8, "cols": 2, "rows": 2, **kw})


def test_a_scan_outside_the_measured_range_is_refused_or_warned_when_forced():
    fast = ScanningJob(arm="mocap", nodes=8, cols=2, rows=2, rate=0.1)  # 6000 mm/min
    with pytest.raises(ValidityError, match="use --force"):
        fast.check()
    warnings = fast.check(force=True)
    assert len(warnings) == 1 and "rate" in warnings[0] and "--force" in warnings[0]


def test_the_scan_summary_is_what_the_command_prints(capsys, monkeypatch, tmp_path):
    argv = [
        "scan",
        "--arm",
        "mocap",
        "--grid",
        "8",
        "--points",
        "2",
        "--depth",
        "2mm",
        "--hold",
        "0.05s",
        "--noise",
        "off",
        "--out",
        "s.csv",
    ]
    printed = _cli_json(capsys, monkeypatch, tmp_path, argv)
    job = ScanningJob(arm="mocap", nodes=8, cols=2, rows=2, depth=2e-3, hold=0.05, sensor="off")
    assert job.check() == []
    api = json.loads(dumps_json(job.run().summary({"csv": "s.csv"})))
    assert _untimed(api) == _untimed(printed)
    assert set(api) == set(printed)


def test_the_palpate_command_sets_up_no_opengl_and_exits_without_collecting(tmp_path):
    """``palpate`` renders nothing through MuJoCo, so it does not let ``import mujoco``
    load glfw (which starts a Python subprocess to read its version: 0.2 s of the main
    job), and a MUJOCO_GL the user set is kept; at exit the objects are frozen out of the
    collector's sight (its passes over them cost 0.7 s of CPU), after every output is
    written: the JSON is whole."""
    code = (
        "import atexit, gc, os, sys\n"
        "atexit.register(lambda: print(gc.get_freeze_count() > 0, file=sys.stderr))\n"
        "from tissuesim.cli import main\n"
        "main(['palpate', '--arm', 'mocap', '--grid', '2', '--hold', '0.1s', '--rerun', 'off',"
        " '--no-plot', '--out', 'p.csv', '--json'])\n"
        "print('glfw' in sys.modules, os.environ['MUJOCO_GL'], file=sys.stderr)\n"
    )
    env = {k: v for k, v in os.environ.items() if k != "MUJOCO_GL"}
    for given, expected in ((None, "False disable"), ("glfw", "True glfw")):
        run = subprocess.run(
            [sys.executable, "-c", code],
            capture_output=True,
            text=True,
            check=True,
            cwd=tmp_path,
            env=env if given is None else {**env, "MUJOCO_GL": given},
        )
        assert run.stderr.strip().splitlines()[-2:] == [expected, "True"]
        assert json.loads(run.stdout)["samples"] > 0


def test_the_collector_is_frozen_at_exit_once_however_often_palpate_runs(tmp_path, monkeypatch):
    import atexit
    import gc

    at_exit = []
    monkeypatch.setattr(atexit, "register", at_exit.append)
    monkeypatch.setattr(atexit, "unregister", lambda f: at_exit.remove(f) if f in at_exit else 0)
    monkeypatch.chdir(tmp_path)
    argv = [
        "palpate",
        "--arm",
        "mocap",
        "--grid",
        "2",
        "--hold",
        "0.1s",
        "--rerun",
        "off",
        "--no-plot",
        "--out",
        "p.csv",
    ]
    for _ in range(2):
        assert main(argv) == 0
    # once, after what the run's imports registered (colorama's...): it runs first at exit
    assert at_exit.count(gc.freeze) == 1 and at_exit[-1] is gc.freeze
    assert gc.get_freeze_count() == 0  # not before the exit


# ----------------------------------------------------------------- the package
def test_import_tissuesim_is_cheap_and_offers_the_entry_points():
    code = (
        "import sys, tissuesim as ts\n"
        "assert not {'mujoco', 'numba', 'dm_control'} & set(sys.modules), sys.modules.keys()\n"
        "names = [n for n in ts.__all__ if n not in ('TissueSimError', '__version__')]\n"
        "assert all(getattr(ts, n) is not None for n in names)\n"
        "assert ts.compare.__name__ == 'compare_curve' and ts.library.get\n"
        "print(len(names))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert int(out.stdout) >= 10
    with pytest.raises(AttributeError, match="no attribute 'nonsense'"):
        tissuesim.nonsense  # noqa: B018


# --------------------------------------------------------------------- control
def test_a_control_job_refuses_a_tissue_the_controller_cannot_model():
    from tissuesim.jobs.control import ForceControlJob

    with pytest.raises(ParameterError, match="nonlinear-wiechert"):
        ForceControlJob("beef-liver-linear")
    with pytest.raises(LibraryError, match="unknown tissue"):
        ForceControlJob("pork")


def test_the_control_report_is_what_the_command_prints(capsys, monkeypatch, tmp_path):
    from tissuesim.jobs.control import ForceControlJob

    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr("tissuesim.jobs.control.DELAY_SEARCH_MS", 3)  # the search is the cost
    assert main(["control", "--case", "nominal", "--json"]) == 0
    printed = json.loads(capsys.readouterr().out)
    result = ForceControlJob(case="nominal").run()
    api = json.loads(dumps_json(result.summary()))
    assert {**api, "lmi_solve_time_s": None} == {**printed, "lmi_solve_time_s": None}
    assert result.metadata()["gains"] == printed["gains"]
    assert printed["delay_margin_ms"]["searched_up_to"] == 3


def test_a_scan_reports_its_force_limit_whatever_its_target():
    """The limit is the tissue's measured 4 mm within the 3 mm sphere's radius, for a depth
    target too (the command's summary has always reported it)."""
    depth = ScanningJob(arm="mocap", nodes=8, cols=2, rows=2, depth=2e-3)
    force = ScanningJob(arm="mocap", nodes=8, cols=2, rows=2, force=4e-3)
    assert depth.scan.max_depth == force.scan.max_depth == 3e-3
    assert depth.deepest == 2e-3 and force.deepest == 3e-3


def test_a_scan_too_long_to_record_is_refused_before_it_is_planned():
    """100 x 100 points held 4000 s each: 4e10 samples, refused without allocating them (the
    plan alone would take 298 GiB)."""
    huge = ScanningJob(arm="mocap", nodes=8, cols=100, rows=100, spacing=0.1e-3, hold=4000.0)
    with pytest.raises(ValidityError, match="samples"):
        huge.check(force=True)
    assert "prepared" not in huge.__dict__
