"""Sweeps on the local process pool: every run a row, failures as rows, resume after a
kill, a crashed worker, a stopped sweep, and the report."""

import contextlib
import io as text_io
import json
import multiprocessing
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

import tissuesim
from tissuesim.cli import main
from tissuesim.curves import read_si_curve
from tissuesim.outputs import Transaction
from tissuesim.stopping import forget_temporary
from tissuesim.sweep import LocalEngine, Outcome, RunResult, SweepFolder, Task, run_sweep, table
from tissuesim.sweep.store import is_temporary

SIMULATE = """
command = "simulate"
seed = 3
[options]
hold = "1s"
dt = "10ms"
[grid]
tissue = ["beef-liver-nonlinear", "pork"]
rate = ["20mm/min", "100mm/min", "750mm/min"]
"""
# six palpations of about 0.3 s each: slow enough to be killed part-way
SLOW = """
command = "palpate"
outputs = []
[options]
arm = "mocap"
grid = 2
[grid]
hold = ["2s", "2.1s", "2.2s", "2.3s", "2.4s", "2.5s"]
"""


def sweep(tmp_path: Path, text: str, *args: str) -> tuple[int, dict]:
    """Run ``tissuesim sweep`` in-process on ``tmp_path/spec.toml`` into ``tmp_path/out``;
    (exit code, JSON report)."""
    path = tmp_path / "spec.toml"
    path.write_text(text)
    buf = text_io.StringIO()
    with contextlib.redirect_stdout(buf):
        code = main(["sweep", str(path), "--out-dir", str(tmp_path / "out"), "--json", *args])
    return code, json.loads(buf.getvalue()) if buf.getvalue() else {}


def rows_of(tmp_path: Path) -> list[dict]:
    return table.read(tmp_path / "out" / "table.parquet")


@pytest.fixture(scope="module")
def liver(tmp_path_factory):
    """SIMULATE swept once for the module (one worker: every process started costs a
    second of imports): (folder, exit code, report, stderr)."""
    tmp = tmp_path_factory.mktemp("liver")
    err = text_io.StringIO()
    with contextlib.redirect_stderr(err):
        code, report = sweep(tmp, SIMULATE, "--workers", "1")
    return tmp, code, report, err.getvalue()


def test_every_run_is_a_row_and_a_failed_run_a_row_with_its_error(liver):
    tmp, code, report, err = liver
    assert code == 0 and report["ran"] == 6 and report["failed"] == 3
    assert err.count("\n") == 1 and "3 of 6 runs failed" in err  # a warning, not an error
    rows = rows_of(tmp)
    assert [r["index"] for r in rows] == list(range(6))
    for r in rows:
        assert (
            r["seed"] is not None and r["version.tissuesim"] == tissuesim.__version__ and r["host"]
        )
        if r["in.tissue"] == "pork":
            assert r["status"] == "failed" and r["error"].startswith("unknown tissue 'pork'")
            assert r["out.peak_force_N"] is None
            continue
        assert r["status"] == "ok" and r["error"] is None
        # the run's full outputs sit beside the row, and agree with it
        folder = tmp / "out" / "runs" / r["task_id"]
        curve = read_si_curve(folder / r["out.csv"])
        assert float(curve.f.max()) == r["out.peak_force_N"]
        assert json.loads((folder / "summary.json").read_text())["samples"] == curve.t.size
    liver = [r for r in rows if r["in.tissue"] == "beef-liver-nonlinear"]
    peaks = [r["out.peak_force_N"] for r in liver]
    # viscous tissue: the faster the loading to the same 4 mm, the higher the peak force
    assert [r["in.rate"] for r in liver] == ["20mm/min", "100mm/min", "750mm/min"]
    assert peaks == sorted(peaks) and peaks[-1] > 1.2 * peaks[0]  # achieved 0.84 -> 1.41 N


def test_strict_exits_1_on_a_failed_row_and_retry_failed_reruns_only_those(liver, capsys):
    tmp = liver[0]
    before = {r["task_id"]: r for r in rows_of(tmp) if r["status"] == "ok"}
    code, report = sweep(tmp, SIMULATE, "--strict")
    err = capsys.readouterr().err
    assert code == 1 and report["ran"] == 0 and report["skipped"] == 6
    assert err.count("\n") == 1 and err.startswith("tissuesim sweep: error: 3 of 6 runs failed")
    code, report = sweep(tmp, SIMULATE, "--retry-failed", "--workers", "1")
    assert code == 0 and report["ran"] == 3 and report["failed"] == 3
    after = {r["task_id"]: r for r in rows_of(tmp) if r["status"] == "ok"}
    assert after == before  # the finished rows were kept as they were, wall times included


def test_the_report_draws_force_against_the_swept_input_per_tissue(liver, capsys):
    tmp = liver[0]
    code, report = sweep(tmp, SIMULATE, "--report")
    assert code == 0 and [Path(p).name for p in report["plots"]] == ["peak_force_N_vs_rate.png"]
    assert Path(report["plots"][0]).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    code, report = sweep(tmp, SIMULATE, "--report", "--metric", "final_force_N")
    assert code == 0 and [Path(p).name for p in report["plots"]] == ["final_force_N_vs_rate.png"]


def test_a_dry_run_lists_the_runs_and_creates_nothing(tmp_path):
    code, report = sweep(tmp_path, SIMULATE, "--dry-run")
    assert code == 0 and len(report["runs"]) == 6
    assert not (tmp_path / "out").exists()
    assert report["runs"][0]["run"].startswith("tissuesim simulate --hold 1s --dt 10ms")
    assert len({r["task_id"] for r in report["runs"]}) == 6
    assert not any(r["finished"] for r in report["runs"])


# four palpations: one ok, one forced beyond the measured depth (a warning), one refused
# by check() (unforced, too deep), one refused when its job is built (no reference area)
JOBS = """
command = "palpate"
outputs = ["csv", "plot", "rerun"]
[options]
arm = "mocap"
grid = 2
hold = "0.1s"
[[case]]
tissue = "beef-liver-nonlinear-specific"
[[case]]
depth = "4.5mm"
force = true
[[case]]
depth = "4.5mm"
[[case]]
tissue = "phase2-2"
"""


def test_a_palpation_run_is_its_job_and_gives_the_rows_and_files_the_command_gave(
    tmp_path, monkeypatch
):
    """A palpate run builds, checks and runs its job in the worker process, no command
    line run (``tissuesim.cli.main`` fails here if called), and keeps what running the
    command gave: status, error line, summary outputs, CSV, stderr, every file."""
    from tissuesim import cli
    from tissuesim.sweep import cli_task, load

    path = tmp_path / "spec.toml"
    path.write_text(JOBS)
    tasks = load(path).tasks

    def runs(name: str) -> list[tuple[RunResult, dict]]:
        out = []
        for t in tasks:
            folder = tmp_path / name / t.id
            folder.mkdir(parents=True)
            result = cli_task.run(t, folder)
            files = {p.name: p.read_bytes() for p in folder.iterdir()}
            if "summary.json" in files:  # it names the outputs in the run's folder
                files["summary.json"] = files["summary.json"].replace(f"{folder}/".encode(), b"")
            out.append((result, files))
        return out

    def untimed(result: RunResult) -> dict:
        drop = set(table.machine_columns(f"out.{k}" for k in result.outputs))
        return {k: v for k, v in result.outputs.items() if f"out.{k}" not in drop}

    def not_called(argv=None):
        raise AssertionError(f"tissuesim.cli.main({argv}) ran: the run is not its job")

    with monkeypatch.context() as m:
        m.setattr(cli, "main", not_called)
        jobs = runs("job")
    monkeypatch.setattr(cli_task, "JOBS", {})  # the command line, as every command once ran
    commands = runs("command")
    assert [r.status for r, _ in jobs] == ["ok", "ok", "failed", "failed"]
    assert "use --force" in jobs[2][0].error and "no reference area" in jobs[3][0].error
    for (job, files), (command, twin) in zip(jobs, commands, strict=True):
        assert (job.status, job.error, untimed(job)) == (
            command.status,
            command.error,
            untimed(command),
        )
        assert sorted(files) == sorted(twin)
        for name in ("palpate.csv", "stderr.txt"):
            assert files.get(name) == twin.get(name), name
        if job.status == "ok":
            assert files["palpate.png"][:8] == b"\x89PNG\r\n\x1a\n" and files["palpate.rrd"]
            summary = json.loads(files["summary.json"])
            assert summary == {**json.loads(twin["summary.json"]), **{k: summary[k] for k in TIMED}}
    assert b"warning: depth 4.5 mm is beyond" in jobs[1][1]["stderr.txt"]


TIMED = ("wall_time_s", "us_per_step", "real_time_factor")
"""The palpation summary's timings of the machine."""


# a scan and a controller design: one run as it is, one forced outside the measured range
# (a warning), one refused by check() or when its job is built
SCAN_JOBS = """
command = "scan"
outputs = ["csv", "plot"]
[options]
arm = "mocap"
grid = 8
points = "2"
hold = "0.05s"
noise = "off"
[[case]]
depth = "2mm"
[[case]]
depth = "1.5mm"
rate = "100mm/s"
force = true
[[case]]
depth = "1.5mm"
rate = "100mm/s"
"""
CONTROL_JOBS = """
command = "control"
outputs = ["plot"]
[options]
case = "nominal"
[[case]]
scene = true
[[case]]
tissue = "beef-liver-linear"
"""
TELEOP_JOBS = """
command = "teleop"
outputs = ["csv", "plot"]
[options]
slave = "lumped"
architecture = "passive"
hold = "0.3s"
[[case]]
delay = "5ms"
[[case]]
target = "6mm"
force = true
[[case]]
target = "6mm"
"""


@pytest.mark.parametrize(
    "text, statuses",
    [
        (SCAN_JOBS, ["ok", "ok", "failed"]),
        (CONTROL_JOBS, ["ok", "failed"]),
        (TELEOP_JOBS, ["ok", "ok", "failed"]),
    ],
    ids=["scan", "control-scene", "teleop"],
)
def test_a_scan_control_or_teleop_run_is_its_job_and_its_summary_is_the_command_s_json(
    text, statuses, tmp_path, monkeypatch, capsys
):
    """A scan, control or teleop run builds, checks and runs its job in the worker process (the
    command line is not run: ``tissuesim.cli.main`` fails if called); its summary is what
    the command prints with ``--json`` for the same options, and it keeps the command's
    files, warnings and error line."""
    from tissuesim import cli
    from tissuesim.sweep import cli_task, load

    monkeypatch.setattr("tissuesim.jobs.control.DELAY_SEARCH_MS", 3)  # the search is the cost
    monkeypatch.chdir(tmp_path)
    path = tmp_path / "spec.toml"
    path.write_text(text)
    main = cli.main

    def not_called(argv=None):
        raise AssertionError(f"tissuesim.cli.main({argv}) ran: the run is not its job")

    def untimed(summary: dict) -> dict:
        flat = cli_task.flatten(summary)
        drop = set(table.machine_columns(f"out.{k}" for k in flat))
        return {k: v for k, v in flat.items() if f"out.{k}" not in drop}

    got, errs = [], []
    for t in load(path).tasks:
        folder, twin = tmp_path / "job" / t.id, tmp_path / "command" / t.id
        folder.mkdir(parents=True)
        twin.mkdir(parents=True)
        with monkeypatch.context() as m:
            m.setattr(cli, "main", not_called)
            result = cli_task.run(t, folder)
        files = {p.name: p.read_bytes() for p in folder.iterdir()}
        capsys.readouterr()
        out = [a.replace(cli_task.FOLDER, str(twin)) for a in t.payload["out"]]
        code = main([*t.payload["argv"], *out])
        printed = capsys.readouterr()
        got.append(result.status)
        errs.append(files.pop("stderr.txt", b"").decode())
        assert errs[-1] == printed.err
        if result.status != "ok":
            assert code == 2 and printed.err.endswith(f": error: {result.error}\n")
            assert not files and not any(twin.iterdir())
            continue
        assert code == 0
        summary = json.loads(files.pop("summary.json").decode().replace(f"{folder}/", ""))
        assert untimed(summary) == untimed(json.loads(printed.out.replace(f"{twin}/", "")))
        assert result.outputs == cli_task.flatten(summary)
        assert sorted(files) == sorted(p.name for p in twin.iterdir())
        for name, data in files.items():
            if name.endswith(".png"):
                assert data[:8] == b"\x89PNG\r\n\x1a\n"
            else:  # the map CSV: the same simulation, the same bytes
                assert data == (twin / name).read_bytes(), name
    assert got == statuses
    if text is not CONTROL_JOBS:  # the forced run's warning, the refused one's error line
        assert "warning" in errs[1] and "--force" in errs[1] and "use --force" in errs[2]


def test_a_killed_sweep_restarted_runs_only_the_missing_rows(tmp_path):
    spec = tmp_path / "spec.toml"
    spec.write_text(SLOW)
    out = tmp_path / "out"
    argv = [
        sys.executable,
        "-m",
        "tissuesim",
        "sweep",
        str(spec),
        "--out-dir",
        str(out),
        "--workers",
        "1",
    ]
    proc = subprocess.Popen(
        argv, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True
    )
    deadline = time.monotonic() + 120
    while len(list(out.glob("runs/*/row.json"))) < 2:
        assert proc.poll() is None, "the sweep ended before it could be killed"
        assert time.monotonic() < deadline
        time.sleep(0.01)
    os.killpg(proc.pid, signal.SIGKILL)  # the driver and its worker, like a lost machine
    proc.wait()
    done = {p.parent.name: p.read_bytes() for p in out.glob("runs/*/row.json")}
    assert 2 <= len(done) < 6
    assert not (out / "table.parquet").exists()  # killed before its end

    code, report = sweep(tmp_path, SLOW, "--workers", "1")
    assert code == 0 and report["skipped"] == len(done) and report["ran"] == 6 - len(done)
    assert {
        p.parent.name: p.read_bytes() for p in out.glob("runs/*/row.json") if p.parent.name in done
    } == done
    rows = rows_of(tmp_path)
    assert len(rows) == 6 and all(r["status"] == "ok" for r in rows)
    assert [p.name for p in out.rglob(".*")] == []  # whatever the kill left, none stays


def test_sigterm_stops_the_sweep_and_its_workers_and_keeps_the_finished_rows(tmp_path, capsys):
    out = tmp_path / "out"
    # a signal that comes late (the sweep already over) must not stop pytest
    previous = signal.signal(signal.SIGTERM, lambda *_: None)

    def stop_after_the_first_row():
        deadline = time.monotonic() + 120
        while not list(out.glob("runs/*/row.json")) and time.monotonic() < deadline:
            time.sleep(0.01)
        os.kill(os.getpid(), signal.SIGTERM)  # the driver only: it must stop its workers

    killer = threading.Thread(target=stop_after_the_first_row, daemon=True)
    killer.start()
    try:
        code, _ = sweep(tmp_path, SLOW, "--workers", "1")
        killer.join(timeout=130)
    finally:
        signal.signal(signal.SIGTERM, previous)
    err = capsys.readouterr().err
    assert code == 143 and err == "tissuesim sweep: terminated\n", err
    assert multiprocessing.active_children() == []  # every worker stopped and reaped
    kept = list(out.glob("runs/*/row.json"))
    assert 1 <= len(kept) < 6
    assert not (out / "table.parquet").exists()  # a stopped sweep writes no output...
    assert [p.name for p in (out / "runs").rglob(".*")] == []  # ...and no half-written file


# ------------------------------------------------------------ column types
def _outcome(status: str, outputs: dict, error: str | None = None) -> Outcome:
    return Outcome(status, error, outputs, {}, 0.5, "host", {"python": "3", "numpy": "2"})


SCHEMA_TASKS = [
    Task(
        "m:f",
        {
            "n": n,
            "rate": f"{n}mm/s",
            "flag": n % 2 == 0,
            "points": n if n < 3 else "3x4",
            **({"indenter-size": "3mm"} if n == 3 else {}),
        },
        7,
        n,
        "/",
    )
    for n in range(4)
]
"""Inputs as a spec gives them: numbers, text, flags, a mixture, one set by a case only."""


def test_the_table_s_column_types_are_fixed_by_the_spec_not_by_the_outcomes():
    """Before, ``error`` was bool when no run failed and string when one did, and a column
    of whole numbers int64 or float64 by the values: two tables did not concatenate. Now
    the head and machine columns have fixed types, ``in.*`` the spec's (even in a table of
    a few finished rows) and numbers are float64."""
    import pyarrow as pa

    inputs = [t.inputs for t in SCHEMA_TASKS]
    ok = [table.row(t, _outcome("ok", {"peak_N": t.index, "note": "x"})) for t in SCHEMA_TASKS]
    failed = [table.row(t, _outcome("failed", {}, "unknown tissue")) for t in SCHEMA_TASKS]
    mixed = [ok[0], failed[1], {**ok[2], "out.peak_N": 2.5}]
    tables = {
        "ok": table.build(ok, inputs),
        "failed": table.build(failed, inputs),
        "mixed": table.build(mixed, inputs),
        "one": table.build(ok[:1], inputs),
    }
    fixed = {
        "task_id": pa.string(),
        "index": pa.int64(),
        "status": pa.string(),
        "error": pa.string(),
        "seed": pa.int64(),
        "in.n": pa.float64(),
        "in.rate": pa.string(),
        "in.flag": pa.bool_(),
        "wall_time_s": pa.float64(),
        "host": pa.string(),
        "version.numpy": pa.string(),
        "in.points": pa.string(),
        "in.indenter-size": pa.string(),
    }
    for name, t in tables.items():
        assert {n: t.schema.field(n).type for n in fixed} == fixed, name
    assert tables["ok"]["error"].null_count == 4  # null when ok
    assert tables["failed"]["error"].to_pylist() == ["unknown tissue"] * 4
    for name in ("ok", "mixed", "one"):  # whole numbers or not, one type
        assert tables[name].schema.field("out.peak_N").type == pa.float64()
    assert tables["mixed"]["out.peak_N"].to_pylist() == [0.0, None, 2.5]
    assert tables["ok"].schema.equals(tables["one"].schema)  # a table of one finished row
    assert tables["one"]["in.points"].to_pylist() == ["0"]  # JSON text, as in the full table
    joined = pa.concat_tables([tables["ok"], tables["one"]])  # same schema: no promotion
    assert joined.num_rows == 5
    everything = pa.concat_tables(list(tables.values()), promote_options="default")
    assert everything.num_rows == 4 + 4 + 3 + 1  # the failed table has no out.* columns


def test_a_real_sweep_table_types_its_columns_the_same_with_or_without_failures(liver):
    import pyarrow.parquet as pq

    schema = pq.read_schema(liver[0] / "out" / "table.parquet")
    assert str(schema.field("error").type) == "string"
    assert str(schema.field("out.peak_force_N").type) == "double"
    assert str(schema.field("out.samples").type) == "double"  # a count in the JSON summary
    assert str(schema.field("in.rate").type) == "string"


def test_every_table_a_running_sweep_writes_has_the_final_schema(tmp_path, monkeypatch):
    """The table is refreshed while the sweep runs (here after every row): from its first
    row on, the spec's inputs fix its in.* columns, and a failure changes no type."""
    from tissuesim.sweep import run as sweep_run

    monkeypatch.setattr(sweep_run, "TABLE_EVERY_S", 0.0)
    schemas = []
    real = table.write

    def write(path, rows, metadata, inputs=None):
        real(path, rows, metadata, inputs)
        schemas.append(table.build(rows, inputs).schema.remove_metadata())

    monkeypatch.setattr(table, "write", write)
    tasks = [
        Task(f"{__name__}:answer", {"n": n, "tag": "x" if n == 4 else n}, 0, i, str(tmp_path))
        for i, n in enumerate((0, 4, 3))
    ]
    run_sweep(tasks, LocalEngine(1), SweepFolder(tmp_path / "out"), "", {})
    assert len(schemas) == 4  # after each of the 3 rows, and at the end
    ins = [{f.name: str(f.type) for f in s if f.name.startswith(("in.", "error"))} for s in schemas]
    assert all(i == {"error": "string", "in.n": "double", "in.tag": "string"} for i in ins)


# ---------------------------------------------------------- stale temporaries
def test_a_resumed_sweep_removes_the_temporaries_a_killed_one_left(tmp_path):
    """A temporary of every kind a kill -9 can leave mid-write (a run's file, its row, the
    table), made by the writer the sweep uses and then forgotten, as a killed process
    forgets it: the next sweep removes them and keeps everything else."""
    tasks = [Task(f"{__name__}:answer", {"n": n}, 0, n, str(tmp_path)) for n in (0, 1)]
    folder = SweepFolder(tmp_path / "out")
    run_sweep(tasks[:1], LocalEngine(1), folder, "", {})
    run = folder.runs / tasks[0].id
    left = []
    for dest in (run / "row.json", run / "square.txt", folder.table, folder.runs / "x" / "y.csv"):
        dest.parent.mkdir(parents=True, exist_ok=True)
        tmp = Transaction().reserve(dest)
        forget_temporary(tmp)  # forgotten: nobody will clean it up in this process
        tmp.write_text("half")
        left.append(tmp)
    assert all(is_temporary(p) for p in left)
    mine = [run / ".notes", run / ".row.json.bak", tmp_path / "out" / "keep.txt"]
    for p in mine:
        p.write_text("the user's")
    summary = run_sweep(tasks, LocalEngine(1), folder, "", {})
    assert summary.skipped == 1 and summary.ran == 1
    assert not any(p.exists() for p in left)
    assert all(p.read_text() == "the user's" for p in mine)
    assert sorted(p.name for p in (tmp_path / "out").rglob(".*")) == [".notes", ".row.json.bak"]


def test_a_second_sweep_in_a_running_sweep_s_folder_is_refused(tmp_path, capsys):
    """One sweep per folder (a lock on it): the second is one error line and exit 2, and
    the first's temporaries, which are not stale, stay."""
    folder = SweepFolder(tmp_path / "out")
    with folder.lock():
        live = Transaction().reserve(tmp_path / "out" / "table.parquet")
        forget_temporary(live)  # the other sweep's: this process does not own it
        code, _ = sweep(tmp_path, SIMULATE)
        assert live.exists()
    err = capsys.readouterr().err
    assert code == 2 and err == (
        f"tissuesim sweep: error: {tmp_path / 'out'}: another sweep is running in this folder\n"
    )
    assert not folder.runs.exists()  # nothing ran


# ------------------------------------------------------ programmatic sweeps
def answer(task: Task, folder: Path) -> RunResult:
    """A test runner: kills its own worker, raises, or squares a number."""
    n = task.inputs["n"]
    if n == 2:
        os.kill(os.getpid(), signal.SIGKILL)  # like a segfault inside MuJoCo
    if n == 4:
        raise ValueError("four is not allowed")
    (folder / "square.txt").write_text(str(n * n))
    return RunResult("ok", outputs={"square": n * n})


def test_a_worker_that_dies_fails_its_run_only_and_is_replaced(tmp_path):
    runner = f"{__name__}:answer"
    tasks = [Task(runner, {"n": n}, 0, n, str(tmp_path)) for n in range(7)]
    folder = SweepFolder(tmp_path / "out")
    summary = run_sweep(tasks, LocalEngine(1), folder, "", {})
    rows = {r["in.n"]: r for r in summary.rows}
    assert len(rows) == 7 and summary.failed == 2
    assert rows[2]["status"] == "failed" and "died during the run (signal 9)" in rows[2]["error"]
    assert rows[4]["error"] == "ValueError: four is not allowed"
    for n in (0, 1, 3, 5, 6):  # the runs after the crash ran on a new worker
        assert rows[n]["out.square"] == n * n
        assert (folder.runs / rows[n]["task_id"] / "square.txt").read_text() == str(n * n)


class _Terminal(text_io.StringIO):
    def __init__(self, tty: bool):
        super().__init__()
        self.tty = tty

    def isatty(self) -> bool:
        return self.tty


@pytest.mark.parametrize("tty", [True, False])
def test_the_progress_bar_is_drawn_only_on_a_terminal(tty):
    from tissuesim.sweep.progress import Progress

    stream = _Terminal(tty)
    bar = Progress(total=4, skipped=1, stream=stream)
    for status in ("ok", "failed", "ok"):
        bar.update(status)
    bar.close()
    if not tty:
        assert stream.getvalue() == ""
        return
    last = stream.getvalue().split("\r")[-1]
    assert last.startswith("sweep [" + "#" * 30 + "] 4/4, 1 failed") and last.endswith("\n")
