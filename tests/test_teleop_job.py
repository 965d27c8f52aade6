"""The teleoperation as a job (:mod:`tissuesim.jobs.teleop`): it refuses what ``tissuesim
teleop`` refuses, and its summary is what ``--json`` prints."""

import json

import pytest

from tissuesim import library
from tissuesim.cli import main
from tissuesim.errors import LibraryError, ParameterError, TissueSimError, ValidityError
from tissuesim.jobs import TeleopJob, TeleopStudyJob


@pytest.fixture
def work(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    monkeypatch.delenv("DISPLAY", raising=False)
    return tmp_path


def _cli_error(argv: list[str], capsys) -> str:
    assert main(argv) == 2
    return capsys.readouterr().err


@pytest.mark.parametrize(
    ("build", "argv", "error"),
    [
        (lambda: TeleopJob(target=6e-3).check(), ["--target", "6mm"], ValidityError),
        (
            lambda: TeleopJob(target=30e-3).check(force=True),
            ["--target", "30mm", "--force"],
            ValidityError,
        ),
        (lambda: TeleopJob(delay=10.0), ["--delay", "10s"], ParameterError),
        (lambda: TeleopJob(duration=3600.0), ["--duration", "1h"], ValidityError),
        (
            lambda: TeleopJob("beef-liver-linear", architecture="model", renderer="polytopic"),
            "--architecture model --renderer polytopic --tissue beef-liver-linear".split(),
            ParameterError,
        ),
        (lambda: TeleopJob("phase1-E-chicken-liver"), ["--tissue", "phase1-E-chicken-liver"], None),
        (lambda: TeleopStudyJob("phase1", participants=0), "--study phase1 --participants 0", None),
    ],
    ids=[
        "beyond-measured",
        "beyond-thickness",
        "delay",
        "duration",
        "polytopic",
        "unusable",
        "study",
    ],
)
def test_the_job_refuses_what_the_command_refuses(build, argv, error, work, capsys):
    argv = argv.split() if isinstance(argv, str) else argv
    with pytest.raises(error or TissueSimError) as caught:
        build()
    assert str(caught.value) in _cli_error(["teleop", *argv], capsys)  # the same words


def test_a_forced_run_beyond_the_measured_depth_is_a_warning_and_unusable_needs_force():
    assert TeleopJob(target=6e-3).check(force=True) == [
        "tissuesim teleop: warning: depth 6 mm is beyond the 4 mm measured, run anyway (--force)"
    ]
    assert TeleopJob(target=3e-3).check() == []
    with pytest.raises(LibraryError, match="unusable"):
        TeleopJob("phase1-E-chicken-liver")
    TeleopJob(library.get("phase1-E-chicken-liver", force=True), slave="lumped")  # given


def test_the_python_api_summarises_the_run_as_json_does(work, capsys):
    argv = "teleop --slave lumped --architecture passive --hold 0.3s --out t.csv --no-plot --json"
    assert main(argv.split()) == 0
    printed = json.loads(capsys.readouterr().out)
    result = TeleopJob(slave="lumped", architecture="passive", hold=0.3).run()
    summary = result.summary({k: printed[k] for k in ("csv", "plot", "rerun")})
    assert summary == printed
    assert summary["outcome"] == "stable" and summary["warnings"] == result.warnings
    meta = result.metadata()
    assert meta["scaling"] == "depth x30, force x10" and meta["slave"] == "lumped"
    assert set(result.table()) == {"time_s", *printed["columns"]}


def test_an_external_master_that_never_comes_is_said_in_the_summary():
    result = TeleopJob(operator="udp", slave="lumped", duration=0.05).run()
    summary = result.summary()
    assert summary["outcome"] == "no client connected" and not summary["bridge"]["connected"]
    assert summary["bridge"]["counts"] == {} and summary["csv"] is None


def test_the_study_summarises_as_json_does(work, capsys):
    argv = "teleop --study phase1 --participants 20 --depth-scale 30 --hold 1s --json"
    assert main(argv.split()) == 0
    printed = json.loads(capsys.readouterr().out)
    job = TeleopStudyJob("phase1", depth_scale=30.0, hold=1.0, participants=20)
    assert job.check() == [] and job.run().summary() == printed
