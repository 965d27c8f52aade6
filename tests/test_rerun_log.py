"""Rerun recordings: read back through rerun's own reader, targets, failure before the run."""

import signal
import subprocess
import sys
import uuid

import numpy as np
import pytest
import rerun as rr

from tissuesim.cli import main
from tissuesim.curves import read_si_curve
from tissuesim.outputs import write_csv


def read_rrd(path, store=None):
    """Entity path -> list of record batches, through rerun's RrdReader (the recording, or
    the blueprint ``store``)."""
    out = {}
    for chunk in rr.chunk.RrdReader(path).stream(store=store):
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


def timed(batches, name, one=False):
    """``(times [s], values)`` of a temporal component, in time order (``one``: the
    first instance of each row, as an array)."""
    rows = []
    for b in batches:
        names = b.schema.names
        if name in names and "sim_time" in names:
            t = b.column(names.index("sim_time")).cast("int64").to_pylist()
            rows += zip(t, b.column(names.index(name)).to_pylist(), strict=True)
    rows.sort(key=lambda r: r[0])
    values = [r[1] for r in rows]
    return np.array([r[0] for r in rows]) * 1e-9, np.array(
        [v[0] for v in values]
    ) if one else values


def static(batches, name):
    """The instances of a static component."""
    return next(
        b.column(b.schema.names.index(name)).to_pylist()[-1]
        for b in batches
        if name in b.schema.names and "sim_time" not in b.schema.names
    )


def rotate(q_xyzw, v):
    """``v`` rotated by a unit quaternion in rerun's (x, y, z, w) order."""
    u, w, v = np.asarray(q_xyzw[:3]), q_xyzw[3], np.asarray(v, dtype=float)
    return v + 2 * np.cross(u, np.cross(u, v) + w * v)


def blueprint_views(path):
    """The views the recording's last blueprint lays out, walked from its viewport:
    ``(class, origin, query expressions)``."""
    reader = rr.chunk.RrdReader(path)
    rows = {}
    for entity, batches in read_rrd(path, reader.blueprints()[-1]).items():
        for b in batches:
            for i, name in enumerate(b.schema.names):
                if ":" in name:
                    rows.setdefault(entity, {})[name] = b.column(i).to_pylist()[-1]
    root = uuid.UUID(bytes=bytes(rows["/viewport"]["ViewportBlueprint:root_container"][0]))
    views, todo = [], [f"container/{root}"]
    while todo:
        item = todo.pop()
        fields = rows[f"/{item}"]
        if item.startswith("container/"):
            todo += fields["ContainerBlueprint:contents"]
        else:
            queries = rows[f"/{item}/ViewContents"]["ViewContents:query"]
            views.append(
                (
                    fields["ViewBlueprint:class_identifier"][0],
                    fields["ViewBlueprint:space_origin"][0],
                    queries,
                )
            )
    return views


VIEW_CLASSES = {
    "Scalars": {"TimeSeries"},
    "TextDocument": {"TextDocument"},
    "Tensor": {"Tensor"},
    "LineStrips2D": {"2D"},
    "Points2D": {"2D"},
    "Image": {"2D"},
    "ViewCoordinates": {"2D", "3D"},
    "Transform3D": {"2D", "3D"},
}
"""Which views show an archetype (any other: a 3-D view)."""


def shows(view, entity):
    """Whether ``view``'s query expressions take in ``entity``."""
    _, origin, queries = view
    hits = {"+": False, "-": False}
    for q in queries:
        sign = "-" if q.startswith("-") else "+"
        expr = q.lstrip("+- ").replace("$origin", origin.rstrip("/"))
        if entity == expr or (expr.endswith("/**") and (entity + "/").startswith(expr[:-2])):
            hits[sign] = True
    return hits["+"] and not hits["-"]


def unshown(path):
    """``(entity, archetype)`` of the recording that no view of its blueprint shows."""
    views = blueprint_views(path)
    missing = []
    for entity, batches in read_rrd(path).items():
        archetypes = {n.split(":")[0] for b in batches for n in b.schema.names if ":" in n}
        for a in sorted(archetypes - {"RecordingInfo"}):  # /__properties: rerun's own
            classes = VIEW_CLASSES.get(a, {"3D"})
            if not any(v[0] in classes and shows(v, entity) for v in views):
                missing.append((entity, a))
    return missing


def test_palpation_recording_matches_the_csv(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    rrd = tmp_path / "run.rrd"
    argv = ["palpate", "--arm", "psm", "--grid", "4", "--hold", "0.2s", "--rerun", f"save:{rrd}"]
    assert main(argv) == 0
    chunks = read_rrd(rrd)
    csv = read_si_curve(tmp_path / "tissuesim-out" / "palpate.csv")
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
    assert "/world/arm/links" in chunks and "/world/indenter" in chunks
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
    job = Palpation(
        spec, specific, protocols.ramp_hold(2e-3, 750e-3 / 60, 0.2, 1e-3), frames_every=20
    )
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
    assert (
        main(["palpate", "--arm", "mocap", "--grid", "2", "--hold", "0.1s", "--rerun", "spawn"])
        == 0
    )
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
    out = subprocess.run(
        [sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True, timeout=120
    )
    assert out.stdout.split()[-2:] == ["0", "False"], out.stderr
    assert (tmp_path / "tissuesim-out" / "palpate.csv").is_file()
    assert not list(tmp_path.rglob("*.rrd"))


def test_fit_recording_has_measured_fitted_and_residuals(tmp_path, capsys):
    curve = tmp_path / "c.csv"
    t = np.linspace(0, 2, 201)
    write_csv(curve, {"time_s": t, "depth_m": 1e-3 * t, "force_N": 0.3 * t + 0.01 * t**2})
    rrd = tmp_path / "fit.rrd"
    assert main(["fit", "--model", "kelvin", "--curve", str(curve), "--rerun", f"save:{rrd}"]) == 0
    chunks = read_rrd(rrd)
    measured = column(chunks["/fit/c.csv/measured"], "Scalars:scalars")
    assert np.allclose([v[0] for v in measured], 0.3 * t + 0.01 * t**2)
    assert "/fit/c.csv/kelvin" in chunks and "/residuals/c.csv/kelvin" in chunks
    assert unshown(rrd) == []  # fit sends no blueprint: the recorder's own shows every curve


def test_control_recording_has_every_case(tmp_path, capsys):
    rrd = tmp_path / "control.rrd"
    assert main(["control", "--case", "nominal", "--rerun", f"save:{rrd}"]) == 0
    chunks = read_rrd(rrd)
    desired = [v[0] for v in column(chunks["/control/nominal/desired"], "Scalars:scalars")]
    assert max(desired) == pytest.approx(0.5) and "/control/nominal/error" in chunks


def record_palpation(
    path, arm, indenter, grid, depth=1e-3, rate=100e-3 / 60, hold=0.1, process=False
):
    """A short palpation recorded through the Recorder as ``tissuesim palpate`` does
    (``process``: by a writer process, as the command does)."""
    from tissuesim import library, protocols, rerun_log
    from tissuesim.outputs import Transaction, writer_process
    from tissuesim.palpation import Palpation, palpate
    from tissuesim.scene import SceneSpec

    spec = SceneSpec(arm=arm, indenter=indenter, grid=grid)
    specific = library.get("beef-liver-nonlinear-specific").specific_params()
    job = Palpation(spec, specific, protocols.ramp_hold(depth, rate, hold, 1e-3), frames_every=20)
    target = rerun_log.Target("save", path)
    with (
        Transaction() as tx,
        writer_process("tissuesim.rerun_log", enabled=process) as writer,
        rerun_log.Recorder(target, "palpate", {"tissue": "liver"}, tx, writer) as log,
    ):
        rec = palpate(job)
        log.palpation(rec)
        log.force_depth(rec)
        log.blueprint()
    return rec


def at(rec, name, times):
    """Column ``name`` of ``rec`` at the samples nearest ``times`` [s]."""
    return rec[name][np.abs(rec.t[None, :] - times[:, None]).argmin(axis=1)]


def test_the_psm_recording_draws_the_indenter_arm_and_force_where_the_run_had_them(tmp_path):
    """The world is z-up; the punch is the scene's box (30 x 30 x 5 mm) and its face,
    carried by the indenter's transform, lies on the recorded contact point in every
    frame; the arm's links run from its base through its six joints to that point; the
    force arrow starts there and points up by the F/T force; force against depth is a
    2-D plot with +y up. Tolerance: the joints are read after a step's integration and
    the tip in its kinematics, one step apart (1.7 um at 100 mm/min; 1e-5 m allowed)."""
    from tissuesim import rerun_log
    from tissuesim.indenters import BODY, Indenter
    from tissuesim.tissue import GridSpec

    rrd = tmp_path / "psm.rrd"
    rec = record_palpation(rrd, "psm", Indenter("flat", 0.03), GridSpec(4, 4, 0.005))
    chunks = read_rrd(rrd)
    z_up = rr.ViewCoordinates.RIGHT_HAND_Z_UP.as_arrow_array().to_pylist()
    assert static(chunks["/world"], "ViewCoordinates:xyz") == z_up == [[3, 5, 1]]  # R, F, U
    face = chunks["/world/indenter/face"]
    half = static(face, "Boxes3D:half_sizes")[0]
    assert np.allclose(half, [0.015, 0.015, BODY / 2])
    t_face = np.array(static(face, "Transform3D:translation")[0])
    q_face = static(face, "Transform3D:quaternion")[0]
    t, p_ind = timed(chunks["/world/indenter"], "Transform3D:translation", one=True)
    _, q_ind = timed(chunks["/world/indenter"], "Transform3D:quaternion", one=True)
    assert len(t) == rec.frames.shape[0] > 3
    tip = np.column_stack([at(rec, f"tip_{a}_m", t) for a in "xyz"])
    bottom = np.array(
        [
            rotate(q, t_face + rotate(q_face, np.array([0, 0, half[2]]))) + p
            for p, q in zip(p_ind, q_ind, strict=True)
        ]
    )
    assert np.abs(bottom - tip).max() < 1e-5  # measured 1.7e-6: that one step
    assert np.ptp(tip[:, 2]) > 5e-4  # the punch moved: frames are not all one pose

    _, strips = timed(chunks["/world/arm/links"], "LineStrips3D:strips")
    chain = np.array([s[0] for s in strips])  # one strip per frame
    assert chain.shape == (len(t), 6 + 2, 3)
    assert np.abs(chain[:, -1] - tip).max() < 1e-5 and np.ptp(chain[:, 0], axis=0).max() < 1e-12
    _, origins = timed(chunks["/world/contact/force"], "Arrows3D:origins")
    _, vectors = timed(chunks["/world/contact/force"], "Arrows3D:vectors")
    assert np.allclose(np.concatenate(origins), tip, rtol=0, atol=1e-8)  # float32
    force = rerun_log.FORCE_ARROW_SCALE * at(rec, "arm_force_N", t)
    assert np.allclose(np.concatenate(vectors), np.column_stack([0 * force, 0 * force, force]))
    assert force.max() > 0

    curve = chunks["/force_vs_depth"]
    assert static(curve, "ViewCoordinates:xyz") == [[3, 1, 6]]  # x right, y up (a plot)
    assert np.allclose(
        static(curve, "LineStrips2D:strips")[0],
        np.column_stack([rec["depth_m"] * 1e3, rec["force_N"]]),
    )
    assert unshown(rrd) == []


def content(path):
    """Every entity's rows (its components and timelines; rerun's row ids and log times
    left out), in a canonical order."""
    out = {}
    for entity, batches in read_rrd(path).items():
        rows = []
        for b in batches:
            names = [n for n in b.schema.names if ":" in n or n in ("sim_time", "step")]
            names = [n for n in names if not n.startswith("RecordingInfo")]
            columns = [b.column(b.schema.names.index(n)).to_pylist() for n in names]
            rows += [repr((names, row)) for row in zip(*columns, strict=True)]
        out[entity] = sorted(rows)
    return out


@pytest.mark.parametrize("arm", ["psm", "mocap"])
def test_a_child_process_records_what_this_process_records(arm, tmp_path):
    """A recording by a writer process: the same entities, components and rows, and the
    same views, as the recording made in this process."""
    from tissuesim.indenters import Indenter
    from tissuesim.tissue import GridSpec

    here, there = tmp_path / "here.rrd", tmp_path / "there.rrd"
    grid = GridSpec(4, 4, 0.005)
    record_palpation(here, arm, Indenter("flat", 0.03), grid)
    record_palpation(there, arm, Indenter("flat", 0.03), grid, process=True)
    mine, child = content(here), content(there)
    assert "/world/tissue/surface" in child and "/metadata" in child
    assert child == mine
    assert sorted(map(repr, blueprint_views(there))) == sorted(map(repr, blueprint_views(here)))
    assert sorted(p.name for p in tmp_path.iterdir()) == ["here.rrd", "there.rrd"]


def test_the_poses_come_from_the_model_the_run_stepped(tmp_path, monkeypatch):
    """No second model of the scene (dm_control took 0.14 s to write its MJCF text alone):
    the run's own poses the arm and the indenter, and one compiled anew without the tissue
    (a recording without its model) records the same."""
    import dataclasses

    from tissuesim import library, protocols, rerun_log
    from tissuesim.indenters import Indenter
    from tissuesim.palpation import Palpation, palpate
    from tissuesim.scene import SceneSpec
    from tissuesim.tissue import GridSpec

    spec = SceneSpec(arm="psm", indenter=Indenter("flat", 0.03), grid=GridSpec(4, 4, 0.005))
    specific = library.get("beef-liver-nonlinear-specific").specific_params()
    rec = palpate(Palpation(spec, specific, protocols.ramp_hold(1e-3, 1e-3, 0.1, 1e-3), 5e-4, 20))
    assert rec.model is not None

    def record(path, r):
        with rerun_log.Recorder(rerun_log.Target("save", path), "palpate", {}) as log:
            log.palpation(r)
            log.blueprint()

    root = type(rec.scene.root)
    with monkeypatch.context() as m:
        m.setattr(root, "to_xml_string", lambda *a, **k: pytest.fail("the scene compiled again"))
        record(tmp_path / "run.rrd", rec)
    record(tmp_path / "anew.rrd", dataclasses.replace(rec, model=None))
    assert content(tmp_path / "run.rrd") == content(tmp_path / "anew.rrd")


def test_a_failed_run_leaves_no_recording_of_its_child(tmp_path):
    """The child writes into the file its caller reserved: killed mid-recording, it leaves
    nothing the caller does not delete."""
    import time

    from tissuesim import rerun_log
    from tissuesim.outputs import Transaction, writer_process

    target = rerun_log.Target("save", tmp_path / "run.rrd")
    with pytest.raises(KeyError):
        with (
            Transaction() as tx,
            writer_process("tissuesim.rerun_log") as writer,
            rerun_log.Recorder(target, "palpate", {}, tx, writer) as log,
        ):
            log.scalars(np.arange(3.0), {"forces/x": np.ones(3)})
            deadline = time.monotonic() + 60
            while not any(p.stat().st_size for p in tmp_path.iterdir()):  # it is recording
                assert time.monotonic() < deadline
                time.sleep(0.01)
            raise KeyError("the run failed")
    assert writer._proc.returncode == -signal.SIGKILL
    assert list(tmp_path.iterdir()) == []


def test_a_recording_by_a_writer_needs_the_caller_s_transaction(tmp_path):
    from tissuesim import rerun_log
    from tissuesim.outputs import writer_process

    target = rerun_log.Target("save", tmp_path / "run.rrd")
    with pytest.raises(ValueError), writer_process("tissuesim.rerun_log") as writer:
        rerun_log.Recorder(target, "palpate", {}, None, writer)


@pytest.mark.parametrize("kind", ["flat", "wedge", "sphere"])
def test_each_indenter_is_its_geom_posed_on_the_contact_point(kind, tmp_path):
    """The kinematic indenter (a mocap body) in each shape: a box, the wedge's mesh
    (6 vertices, its edge on the contact point) or a sphere of the indenter's radius
    whose centre is one radius above it, in every frame (to 1e-8 m: the pose is the
    recorded tip's; rerun keeps positions in float32, 6e-10 m at 10 mm)."""
    from tissuesim.indenters import Indenter
    from tissuesim.tissue import GridSpec

    rrd = tmp_path / f"{kind}.rrd"
    ind = Indenter.default(kind)
    rec = record_palpation(rrd, "mocap", ind, GridSpec(2, 2, 0.01), rate=750e-3 / 60, hold=0.05)
    chunks = read_rrd(rrd)
    face = chunks["/world/indenter/face"]
    t_face = np.array(static(face, "Transform3D:translation")[0])
    q_face = static(face, "Transform3D:quaternion")[0]
    t, p_ind = timed(chunks["/world/indenter"], "Transform3D:translation", one=True)
    _, q_ind = timed(chunks["/world/indenter"], "Transform3D:quaternion", one=True)
    tip = np.column_stack([at(rec, f"tip_{a}_m", t) for a in "xyz"])

    def world(local):  # face-frame points -> world, one frame per row of the result
        return np.array(
            [
                [rotate(q, t_face + rotate(q_face, v)) + p for v in local]
                for p, q in zip(p_ind, q_ind, strict=True)
            ]
        )

    if kind == "flat":
        half = static(face, "Boxes3D:half_sizes")[0]
        assert np.allclose(half[:2], ind.size / 2)
        low = world([[0, 0, half[2]]])[:, 0]
    elif kind == "sphere":
        assert np.allclose(static(face, "Ellipsoids3D:half_sizes")[0], ind.size)
        low = world([[0, 0, 0]])[:, 0] - [0, 0, ind.size]
    else:
        v = np.array(static(face, "Mesh3D:vertex_positions"))
        assert v.shape == (6, 3)
        corners = world(v)  # MuJoCo keeps a mesh in its principal axes: order in the world
        edge = corners[:, np.argsort(corners[0, :, 2])[:2]]  # the two lowest: the tip edge
        assert np.allclose(np.linalg.norm(edge[:, 0] - edge[:, 1], axis=1), ind.size)
        low = edge.mean(axis=1)
    assert np.abs(low - tip).max() < 1e-8  # measured 4e-10
    assert "/world/arm/links" not in chunks and unshown(rrd) == []


def test_teleop_recordings_get_a_blueprint_that_shows_every_entity(tmp_path, monkeypatch, capsys):
    """teleop never asks for a blueprint: the recorder sends one when it closes, and it
    takes in every series (the loop's trace as well as the session's) and the scene."""
    monkeypatch.chdir(tmp_path)
    rrd = tmp_path / "teleop.rrd"
    argv = ["teleop", "--grid", "2", "--duration", "0.3s", "--no-plot", "--rerun", f"save:{rrd}"]
    assert main(argv) == 0
    views = blueprint_views(rrd)
    assert {"3D", "TimeSeries", "TextDocument"} <= {v[0] for v in views}
    chunks = read_rrd(rrd)
    assert "/teleop/force/slave" in chunks and "/world/indenter/face" in chunks
    assert unshown(rrd) == []
