"""Scanning palpation: rasters (depth and force targets, kinematic and PSM), the force sensor
model, sliding scans (constant depth, constant force with the chapter 5 controller), the CLI."""

import json
import math

import numpy as np
import pytest

from tissuesim import library, protocols, scene
from tissuesim.cli import main
from tissuesim.curves import read_si_curve
from tissuesim.drivers.phases import ScanPhase
from tissuesim.errors import ProtocolError
from tissuesim.indenters import Indenter
from tissuesim.palpation import Palpation, palpate
from tissuesim.rheology.kernel import spring_force
from tissuesim.scan import IDEAL_SENSOR, THESIS_SENSOR, RasterScan, remeasure, run_raster
from tissuesim.scan.sensor import OPTOFORCE_RESOLUTION
from tissuesim.scan.sliding import SlidingScan, reference_area, run_sliding
from tissuesim.tissue import GridSpec
from tissuesim.tissue.maps import TissueMap
from tissuesim.tissue.regions import Disc

LIVER = library.get("beef-liver-nonlinear-specific").specific_params()  # Table 4.6
GRID = GridSpec(32, 32, 0.02 / 32)
PROBE = Indenter("sphere", 0.003)
DISC = TissueMap(LIVER, (Disc(stiffness_scale=8.2, center=(0.0, 0.0), radius=2e-3),))
RATE = 750e-3 / 60


def spec(arm="mocap"):
    return scene.SceneSpec(arm=arm, indenter=PROBE, grid=GRID)


def test_a_raster_point_presses_like_a_palpation_of_the_fresh_tissue():
    """The first point of a raster is the palpation of the same point with the same ramp
    (from the same lift, at the same rate) and hold: the tissue reactions agree at every
    sample of the press (achieved 2e-14 of peak; bound 1e-12)."""
    job = RasterScan(spec(), LIVER, cols=2, rows=1, spacing=6e-3)
    rec = run_raster(job).recording
    first = (rec["scan_point"] == 0) & (rec["scan_phase"] >= 1) & (rec["scan_phase"] <= 2)
    press = rec["force_N"][first]
    x0 = job.points()[0]
    h = protocols.ramp_hold(job.depth, RATE, job.hold, 1e-3)
    ref = palpate(Palpation(spec(), LIVER, h, clearance=job.lift, at=tuple(x0)))
    ref_f = ref["force_N"][: press.size - 40]  # the raster's press starts 40 steps above
    assert np.abs(press[40:] - ref_f).max() <= 1e-12 * ref_f.max()
    assert rec["depth_m"][first][-1] == pytest.approx(job.depth, abs=1e-15)


def test_the_psm_raster_agrees_with_the_kinematic_one():
    """The PSM presses along its shaft, tilted by the remote centre (the sphere's lowest point
    aimed to hold over each point): the stiffness of every point, on the steep edge of a
    stiff disc, agrees with the kinematic indenter's within 2 % (achieved 1.3 %: the tip
    holds 2 um short of the depth and 15 um beside the point)."""
    kw = dict(tissue=DISC, cols=2, rows=2, spacing=3e-3, hold=0.1)
    mocap = run_raster(RasterScan(spec("mocap"), **kw)).map
    psm = run_raster(RasterScan(spec("psm"), **kw)).map
    assert psm.stiffness == pytest.approx(mocap.stiffness, rel=0.02)
    assert psm.depth == pytest.approx(mocap.depth, abs=1e-5)
    assert np.hypot(psm.x - mocap.x, psm.y - mocap.y).max() <= 5e-5


def test_a_force_target_stops_shallower_on_a_stiffer_point():
    """Force target 4 mN: every hold is at least the target and at most 15 % above it (the
    low-passed reading lags the exponential rise: achieved 9 to 12 %), and the point on the 8.2x
    disc stops shallower than those beside it."""
    job = RasterScan(
        spec(), DISC, cols=3, rows=1, spacing=4e-3, depth=None, force=4e-3, max_depth=3e-3
    )
    r = run_raster(job)
    assert np.all(r.map.force >= 4e-3) and np.all(r.map.force <= 1.15 * 4e-3)
    assert r.map.depth[1] < 0.8 * min(r.map.depth[0], r.map.depth[2])
    assert not r.reached_max.any()
    assert r.map.footprint_var is None  # the depths differ: no footprint, no area


def test_the_sensor_reads_in_resolution_steps_and_a_reread_is_the_same_run():
    """The thesis's sensor: every reading a multiple of 2.5 mN; its error has the standard
    deviation of noise plus quantisation, ``sqrt(s^2 + q^2 / 12)`` = 2.60 mN (achieved 2.51;
    bound 10 %); and :func:`remeasure` with the run's seed reproduces it exactly."""
    r = run_raster(
        RasterScan(spec(), LIVER, cols=2, rows=1, spacing=6e-3, sensor=THESIS_SENSOR, seed=5)
    )
    reading = r.recording["force_measured_N"]
    steps = reading / OPTOFORCE_RESOLUTION
    assert np.abs(steps - np.round(steps)).max() <= 1e-9
    err = reading - r.recording["contact_force_N"]
    q = OPTOFORCE_RESOLUTION
    assert err.std() == pytest.approx(math.sqrt(q * q + q * q / 12), rel=0.1)
    assert abs(err.mean()) <= 3 * err.std() / math.sqrt(err.size)  # unbiased (dithered)
    again = remeasure(r, THESIS_SENSOR, 5)
    assert np.array_equal(again.recording["force_measured_N"], reading)
    assert np.array_equal(again.map.stiffness, r.map.stiffness)
    with pytest.raises(ProtocolError, match="depth-target"):
        remeasure(
            run_raster(
                RasterScan(spec(), LIVER, cols=1, rows=1, depth=None, force=3e-3, max_depth=3e-3)
            ),
            IDEAL_SENSOR,
            0,
        )


def test_sliding_at_constant_depth_keeps_the_depth_and_finds_the_disc():
    """The kinematic indenter slides 3 rows 2.5 mm apart at 3 mm depth: the depth is the
    target at every sliding sample (achieved 9e-19 m), and the map's centre is within one
    spacing of the disc's (achieved 0.008 mm)."""
    job = SlidingScan(spec(), DISC, cols=5, rows=3, spacing=2.5e-3)
    r = run_sliding(job)
    sliding = r.recording["scan_phase"] == ScanPhase.SLIDE
    assert np.abs(r.recording["depth_m"][sliding] - 3e-3).max() <= 1e-15
    from tissuesim import detection

    det = detection.detect(r.map)
    assert det.found and math.dist(det.centre, (0.0, 0.0)) <= 2.5e-3


def test_the_psm_slides_at_constant_depth_on_its_plan():
    """The PSM follows the same sliding path by IK, its tilted sphere's lowest point on the
    path (its planned-arm driver fails the run if the tip strays 0.5 mm): its map agrees
    with the kinematic indenter's within 1 % (achieved 0.21 %)."""
    kw = dict(tissue=DISC, cols=3, rows=2, spacing=3e-3, speed=0.01)
    mocap = run_sliding(SlidingScan(spec("mocap"), **kw)).map
    psm = run_sliding(SlidingScan(spec("psm"), **kw)).map
    assert psm.stiffness == pytest.approx(mocap.stiffness, rel=0.01)


def test_sliding_at_constant_force_holds_it_with_the_chapter_5_controller():
    """Constant 4 mN while sliding over the 8.2x disc at 5 mm/s (ideal sensor): far from
    the disc the tissue's force stays within 0.05 mN of the desired (achieved 0.019 mN);
    climbing onto the disc and off it, the loop lags the stiffness change it must follow
    (its gain, the thesis's LMI design, is about 1 m/s per N: 1.25 mm/s of depth change
    costs about 1.3 mN), within 2.5 mN (achieved 1.74 mN); the probe rides shallower over
    the disc (achieved 1.81 mm against 2.86 mm)."""
    job = SlidingScan(
        spec(), DISC, cols=7, rows=1, spacing=2.2e-3, depth=None, force=4e-3, max_depth=3e-3
    )
    r = run_sliding(job)
    rec = r.recording
    on = (rec["scan_phase"] == ScanPhase.SLIDE) & (rec["force_desired_N"] == 4e-3)
    err = rec["force_N"][on] - 4e-3
    far = np.abs(rec["tip_x_m"][on]) > 6e-3
    assert far.sum() > 100 and np.abs(err[far]).max() <= 5e-5
    assert np.abs(err).max() <= 2.5e-3
    assert r.map.depth[3] < 0.7 * min(r.map.depth[0], r.map.depth[6])


def test_the_controller_s_reference_area_is_the_sphere_s_contact():
    """The reference element (base x area) has, at the depth the continuum sphere model
    reaches the force, the force the simulated sphere press gives at 3 mm: the continuum
    ``F(d) = 2 pi int_0^d f(u)(R - d + u) du`` against the grid's sum (achieved 0.19 %)."""
    r = run_raster(RasterScan(spec(), LIVER, cols=1, rows=1))
    force = float(r.map.force[0])
    area = reference_area(LIVER, PROBE, force, GRID.size)
    net = LIVER.network()
    ks = np.concatenate([net.k0, net.k[:, 0]])
    kappas = np.concatenate([net.kappa0, net.kappa[:, 0]])
    f_at_3mm = float(spring_force(ks, kappas, np.full(3, 3e-3)).sum())
    assert area * f_at_3mm == pytest.approx(force, rel=0.01)


@pytest.mark.parametrize(
    ("kw", "message"),
    [
        (dict(depth=4e-3), "beyond its radius"),
        (dict(cols=20, spacing=2e-3), "beyond the"),
        (dict(force=3e-3), "a depth or to a force"),
        (dict(hold=-1.0), "hold must be >= 0"),
    ],
    ids=["deeper-than-sphere", "beyond-patch", "depth-and-force", "negative-hold"],
)
def test_a_bad_scan_is_refused_before_it_runs(kw, message):
    with pytest.raises(ProtocolError, match=message):
        RasterScan(spec(), LIVER, **kw)


# -------------------------------------------------------------------- CLI
def test_cli_scan_writes_the_map_the_trace_and_the_truth(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    argv = [
        "scan",
        "--arm",
        "mocap",
        "--points",
        "3",
        "--spacing",
        "3mm",
        "--hold",
        "0.1s",
        "--tissue-map",
        "liver-metastasis",
        "--out",
        "m.csv",
        "--plot",
        "m.png",
        "--trace",
        "t.csv",
        "--json",
    ]
    assert main(argv) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["detection"]["found"] and out["ground_truth"]["region"] == "metastasis"
    assert out["ground_truth"]["localisation_error_m"] < 3e-3
    assert out["map"]["points"] == 9 and out["sensor"]["resolution_N"] == 2.5e-3
    header = (tmp_path / "m.csv").read_text().splitlines()[0].split(",")
    assert header[:5] == ["x_m", "y_m", "depth_m", "force_N", "stiffness_N_per_m"]
    assert "true_ratio" in header
    trace = read_si_curve(tmp_path / "t.csv")
    assert trace.t.size == out["samples"]
    assert (tmp_path / "m.png").stat().st_size > 0


def test_cli_palpate_takes_a_tissue_map(tmp_path, capsys, monkeypatch):
    """The 30 mm punch over the whole patch: the metastasis (4 mm disc, 8.2x, 3.1 % of the
    area) raises the force by about its excess share (achieved +23 %; 3.1 % x 7.2 = 22.6 %)."""
    monkeypatch.chdir(tmp_path)
    base = [
        "palpate",
        "--arm",
        "mocap",
        "--grid",
        "16",
        "--hold",
        "0.1s",
        "--no-plot",
        "--rerun",
        "off",
        "--out",
        "p.csv",
        "--json",
    ]
    assert main(base) == 0
    plain = json.loads(capsys.readouterr().out)
    assert main([*base, "--tissue-map", "liver-metastasis"]) == 0
    mapped = json.loads(capsys.readouterr().out)
    assert mapped["tissue_map"]["regions"][0]["stiffness_scale"] == 8.2
    assert plain["tissue_map"] is None
    excess = math.pi * 2e-3**2 / 4e-4 * 7.2
    assert mapped["peak_force_N"] / plain["peak_force_N"] - 1 == pytest.approx(excess, rel=0.2)
