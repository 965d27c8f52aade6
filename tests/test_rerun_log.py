"""Rerun recordings: read back through rerun's own reader, targets, failure before the run."""

import subprocess
import sys

import numpy as np
import pytest
import rerun as rr

from tissuesim import io
from tissuesim.cli import main


def read_rrd(path):
    """Entity path -> list of record batches, through rerun's RrdReader."""
    out = {}
    for chunk in rr.chunk.RrdReader(path).stream():
        out.setdefault(str(chunk.entity_path), []).append(chunk.to_record_batch())
    return out


def column(batches, name):
    values = []
    for b in batches:
        if name in b.schema.names:
            col = b.column(b.schema.names.index(name))
            if str(col.type).startswith("duration"):  # nanoseconds as integers
                col = col.cast("int64")
            values += col.to_pylist()
    return values


def test_palpation_recording_matches_the_csv(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    rrd = tmp_path / "run.rrd"
    argv = ["palpate", "--arm", "psm", "--grid", "4", "--hold", "0.2s", "--rerun", f"save:{rrd}"]
    assert main(argv) == 0
    chunks = read_rrd(rrd)
    csv = io.read_si_curve(tmp_path / "tissuesim-out" / "palpate.csv")
    forces = np.array([v[0] for v in column(chunks["/forces/tissue_reaction"], "Scalars:scalars")])
    times = np.array(column(chunks["/forces/tissue_reaction"], "sim_time")) * 1e-9
    order = np.argsort(times, kind="stable")  # rerun may store a series in several chunks
    forces, times = forces[order], times[order]
    assert np.array_equal(forces, csv.f)  # row for row, bit for bit
    assert np.allclose(times, csv.t, atol=1e-9)
    contact = column(chunks["/forces/contact"], "Scalars:scalars")
    assert len(contact) == csv.t.size
    vertices = column(chunks["/world/tissue/surface"], "Mesh3D:vertex_positions")
    assert len(vertices) > 10 and all(len(v) == 16 for v in vertices)  # 4 x 4 grid
    meta = column(chunks["/metadata"], "TextDocument:text")
    text = meta[0][0] if isinstance(meta[0], list) else meta[0]
    assert "beef-liver-nonlinear-specific" in text and "mujoco" in text
    assert "/world/arm" in chunks
    branches = column(chunks["/centre_node/branch_1"], "Scalars:scalars")
    assert len(branches) == csv.t.size and max(v[0] for v in branches) > 0


def test_a_live_stream_continues_the_step_timeline_across_pieces(tmp_path, monkeypatch):
    """A live viewer gets the recording in pieces while the run goes on (the CLI streams
    only to spawn and serve targets; here the same calls go into a file): the pieces
    together are the finished run, row for row, and the step index continues across
    them (no restart at 0 per piece), surface frames included (sent 3 per call here)."""
    from tissuesim import library, protocols, rerun_log
    from tissuesim.indenters import Indenter
    from tissuesim.palpation import Palpation, palpate
    from tissuesim.scene import SceneSpec
    from tissuesim.tissue import GridSpec

    monkeypatch.setattr(rerun_log, "_FRAMES_PER_SEND", 3)
    rrd = tmp_path / "run.rrd"
    spec = SceneSpec(arm="mocap", indenter=Indenter("flat", 0.03), grid=GridSpec(2, 2, 0.01))
    specific = library.get("beef-liver-nonlinear-specific").specific_params()
    job = Palpation(spec, specific, protocols.ramp_hold(2e-3, 750e-3 / 60, 0.2, 1e-3),
                    frames_every=20)  # fmt: skip
    with rerun_log.Recorder(rerun_log.Target("save", rrd), "palpate", {}) as log:
        rec = palpate(job, stream=log.palpation, stream_every=100)
        log.palpation(rec)
    pieces = read_rrd(rrd)["/forces/tissue_reaction"]
    steps = column(pieces, "step")
    forces = [v[0] for v in column(pieces, "Scalars:scalars")]
    assert len(pieces) > 1 and steps == list(range(rec.t.size))
    assert forces == rec["force_N"].tolist()
    frames = column(read_rrd(rrd)["/world/tissue/surface"], "Mesh3D:vertex_positions")
    assert len(frames) == rec.frames.shape[0] > 1


def test_spawn_without_a_display_saves_instead(tmp_path, monkeypatch, capsys):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    monkeypatch.chdir(tmp_path)
    assert main(["palpate", "--arm", "mocap", "--grid", "2", "--hold", "0.1s",
                 "--rerun", "spawn"]) == 0  # fmt: skip
    assert "no display" in capsys.readouterr().err
    assert (tmp_path / "tissuesim-out" / "palpate.rrd").stat().st_size > 0


@pytest.mark.parametrize("bad", ["save:/nonexistent/dir/x.rrd", "save:x.txt", "tcp://nowhere"])
def test_bad_recording_target_fails_before_the_run(bad, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert main(["palpate", "--arm", "mocap", "--grid", "2", "--rerun", bad]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err
    assert not (tmp_path / "tissuesim-out" / "palpate.csv").exists()


def test_off_records_nothing_and_never_loads_rerun(tmp_path):
    """``--rerun off``: the run writes its CSV and no recording anywhere, and rerun is never
    imported (the core runs without the viewer)."""
    code = (
        "import sys; from tissuesim.cli import main;"
        "rc = main(['palpate', '--arm', 'mocap', '--grid', '2', '--hold', '0.1s', '--rerun',"
        " 'off', '--no-plot']); print(rc, 'rerun' in sys.modules)"
    )
    out = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True,
                         text=True, timeout=120)  # fmt: skip
    assert out.stdout.split()[-2:] == ["0", "False"], out.stderr
    assert (tmp_path / "tissuesim-out" / "palpate.csv").is_file()
    assert not list(tmp_path.rglob("*.rrd"))


def test_fit_recording_has_measured_fitted_and_residuals(tmp_path, capsys):
    curve = tmp_path / "c.csv"
    t = np.linspace(0, 2, 201)
    io.write_csv(curve, {"time_s": t, "depth_m": 1e-3 * t, "force_N": 0.3 * t + 0.01 * t**2})
    rrd = tmp_path / "fit.rrd"
    assert main(["fit", "--model", "kelvin", "--curve", str(curve), "--rerun", f"save:{rrd}"]) == 0
    chunks = read_rrd(rrd)
    measured = column(chunks["/fit/c.csv/measured"], "Scalars:scalars")
    assert np.allclose([v[0] for v in measured], 0.3 * t + 0.01 * t**2)
    assert "/fit/c.csv/kelvin" in chunks and "/residuals/c.csv/kelvin" in chunks


def test_control_recording_has_every_case(tmp_path, capsys):
    rrd = tmp_path / "control.rrd"
    assert main(["control", "--case", "nominal", "--rerun", f"save:{rrd}"]) == 0
    chunks = read_rrd(rrd)
    desired = [v[0] for v in column(chunks["/control/nominal/desired"], "Scalars:scalars")]
    assert max(desired) == pytest.approx(0.5) and "/control/nominal/error" in chunks
