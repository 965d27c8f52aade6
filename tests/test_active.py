"""Active palpation: the phantom set, the map estimate and its scores, the strategies
(on a synthetic stiffness field, no simulation), one fast press and one benchmark run in
the simulator, and the bench-palpation command."""

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from tissuesim.active import Presser, PressSetup, estimate, make_strategy, phantoms, run_one
from tissuesim.active.bench import score_presses
from tissuesim.active.estimate import EVAL_SPACING, eval_grid
from tissuesim.active.phantoms import folder
from tissuesim.active.press import Press
from tissuesim.active.score import PATCH, score
from tissuesim.cli import main
from tissuesim.errors import OptionError, ProtocolError

ROOT = Path(__file__).resolve().parents[1]
HALF = 6e-3
BY_NAME = {p.name: p for p in phantoms()}


def field(xy, centre=(1e-3, -0.5e-3), radius=2e-3, ratio=4.0, slope=0.0):
    """A synthetic stiffness [N/m]: 1.6 N/m (the liver's under the fast press), a disc
    ``ratio`` times stiffer blurred over 1 mm, and a gradient ``slope`` [1/m] along x."""
    r = np.hypot(xy[..., 0] - centre[0], xy[..., 1] - centre[1])
    inside = 0.5 * (1 - np.tanh((r - radius) / 1e-3))
    return 1.6 * (1 + (ratio - 1) * inside) * (1 + slope * xy[..., 0])


def synthetic_run(name, rng, f=field, budget=30, noise=0.03):
    """A strategy on ``f`` with 3 % multiplicative noise per press: the presses."""
    strat = make_strategy(name, HALF, rng, budget)
    presses = []
    while (pt := strat.next_press(presses)) is not None:
        assert abs(pt[0]) <= HALF and abs(pt[1]) <= HALF
        S = float(f(np.array(pt))) * (1 + noise * rng.standard_normal())
        presses.append(Press(pt[0], pt[1], S, noise * S, 0.2))
    return presses


# ------------------------------------------------------------------ phantoms
def test_the_shipped_phantoms_are_what_the_script_writes(tmp_path):
    """Reproducible from their seeds: the script writes the shipped files byte for byte."""
    subprocess.run(
        [sys.executable, str(ROOT / "scripts" / "make_phantoms.py"), "--out", str(tmp_path)],
        check=True,
        capture_output=True,
    )
    shipped = sorted(p.name for p in folder().iterdir() if p.is_file())
    assert shipped == sorted(p.name for p in tmp_path.iterdir())
    for name in shipped:
        assert (tmp_path / name).read_bytes() == (folder() / name).read_bytes(), name


def test_the_phantom_sets_cover_the_design():
    """14 phantoms: 2 without an inclusion, 10 with one, 2 with two and three; the truth
    of the gradient is empty; diameters 2-10 mm, ratios 2-10, depths 0-6 mm."""
    assert len(BY_NAME) == 14
    sets = {s: [p.name for p in phantoms(s)] for s in ("none", "single", "multi")}
    assert sets["none"] == ["uniform", "gradient"] and len(sets["single"]) == 10
    assert [len(BY_NAME[n].truth(PATCH)) for n in sets["multi"]] == [2, 3]
    assert BY_NAME["gradient"].truth(PATCH) == [] and len(BY_NAME["gradient"].map.regions) == 1
    regions = [r for p in BY_NAME.values() for r in p.truth_regions()]
    assert min(r.stiffness_scale for r in regions) == 2.0
    assert max(r.stiffness_scale for r in regions) == 10.0
    assert {r.depth for r in regions} == {0.0, 3e-3, 6e-3}
    areas = [r.geometry(PATCH)[1] for r in regions]
    assert min(areas) == pytest.approx(math.pi * 1e-6) and max(areas) == pytest.approx(
        math.pi * 25e-6
    )
    with pytest.raises(OptionError, match="unknown phantom"):
        phantoms("single,nope")


# ---------------------------------------------------------- estimate, score
def test_a_perfect_estimate_scores_one_and_a_shifted_one_a_false_inclusion():
    ph = BY_NAME["single-d4-r8.2"]
    xy, shape = eval_grid(HALF)
    truth = ph.truth_mask(xy, PATCH)
    est = estimate(
        synthetic_run("raster", np.random.default_rng(0)), HALF, np.random.default_rng(1)
    )
    perfect = type(est)(
        xy,
        shape,
        est.mu,
        est.sd,
        est.h,
        True,
        truth,
        [{"centre_m": ph.truth(PATCH)[0]["centre_m"], "area_m2": 0.0, "mask": truth}],
        0.0,
        7.2,
    )
    s = score(perfect, ph)
    assert (s["iou"], s["sensitivity"], s["specificity"]) == (1.0, 1.0, 1.0)
    assert s["localisation_error_m"] == 0.0 and s["false_inclusions"] == 0
    assert s["area_error"] == 0.0 and s["symmetric_difference_m2"] == 0.0
    near = np.roll(truth.reshape(shape), 2, axis=1).ravel()  # 1 mm along x: a part overlaps
    s = score(
        type(est)(
            xy,
            shape,
            est.mu,
            est.sd,
            est.h,
            True,
            near,
            [{"centre_m": np.zeros(2), "area_m2": 0.0, "mask": near}],
            0.0,
            7.2,
        ),
        ph,
    )
    both, either = (near & truth).sum(), (near | truth).sum()
    assert 0 < both < either and s["iou"] == pytest.approx(both / either)
    assert s["sensitivity"] == pytest.approx(both / truth.sum()) and s["missed"] == 0
    moved = np.roll(truth.reshape(shape), 12, axis=0).ravel()  # 6 mm along y: no overlap
    assert not (moved & truth).any()
    s = score(
        type(est)(
            xy,
            shape,
            est.mu,
            est.sd,
            est.h,
            True,
            moved,
            [{"centre_m": np.zeros(2), "area_m2": 0.0, "mask": moved}],
            0.0,
            7.2,
        ),
        ph,
    )
    assert s["false_inclusions"] == 1 and s["missed"] == 1 and s["iou"] == 0.0
    assert s["symmetric_difference_m2"] == pytest.approx(2 * truth.sum() * EVAL_SPACING**2)


def test_the_raster_map_finds_a_disc_and_not_a_gradient():
    """On the synthetic field (81 presses, 3 % noise): the 4x disc found within 0.3 mm
    (achieved 0.05 mm); a 40 %-across-12 mm gradient alone, and uniform tissue: nothing."""
    rng = np.random.default_rng(3)
    est = estimate(synthetic_run("raster", rng), HALF, rng)
    assert est.found and len(est.components) == 1
    assert math.dist(est.components[0]["centre_m"], (1e-3, -0.5e-3)) < 0.3e-3
    for slope, ratio in ((40.0 / 1.2, 1.0), (0.0, 1.0)):

        def f(xy, slope=slope, ratio=ratio):
            return field(xy, ratio=ratio, slope=slope)

        est = estimate(synthetic_run("raster", rng, f), HALF, rng)
        assert not est.found and not est.mask.any()


# ------------------------------------------------------------------ strategies
def test_raster_is_todays_nine_by_nine_serpentine():
    s = make_strategy("raster", HALF, np.random.default_rng(0))
    pts = []
    while (p := s.next_press(pts)) is not None:
        pts.append(p)
    assert len(pts) == 81 and pts[0] == (-6e-3, -6e-3) and pts[8] == (6e-3, -6e-3)
    assert pts[9] == pytest.approx((6e-3, -4.5e-3))  # the second row backwards
    assert max(math.dist(a, b) for a, b in zip(pts, pts[1:], strict=False)) == pytest.approx(1.5e-3)


def test_the_level_set_search_presses_near_the_boundary():
    """After the 3 x 3 design, ILS-UCB presses close to the disc's edge (r = 2 mm): median
    distance from it under 1 mm (achieved ~0.5), nearer than uncertainty sampling's,
    which spreads over the area."""
    far = {}
    for name in ("gp-levelset", "gp-uncertainty"):
        presses = synthetic_run(name, np.random.default_rng(5), budget=25)[9:]
        r = [math.hypot(p.x - 1e-3, p.y + 0.5e-3) for p in presses]
        far[name] = float(np.median(np.abs(np.array(r) - 2e-3)))
    assert far["gp-levelset"] < 1e-3 and far["gp-levelset"] < far["gp-uncertainty"]


def test_the_stopping_rule_stops_on_uniform_tissue_before_the_budget():
    """With nothing to find the boundary uncertainty vanishes quickly: gp-levelset-stop
    uses fewer than its 30 presses, gp-levelset all of them."""

    def flat(xy):
        return field(xy, ratio=1.0)

    rng = np.random.default_rng(7)
    assert len(synthetic_run("gp-levelset-stop", rng, flat)) < 30
    assert len(synthetic_run("gp-levelset", rng, flat)) == 30


def test_the_search_does_not_stop_on_a_finding_one_press_makes():
    """A uniform tissue whose one design press reads 30 % high (a noise outlier): the map
    shows an inclusion resting on that press alone, and the search goes on; a second
    press confirming it is what a stop needs (:data:`SUPPORT`)."""
    from tissuesim.active.strategies.base import SUPPORT, supporting

    strat = make_strategy("gp-levelset-stop", HALF, np.random.default_rng(3))
    presses = []
    for k in range(9):  # the 3 x 3 design
        x, y = strat.next_press(presses)
        S = 1.6 * (1.3 if k == 4 else 1.0)
        presses.append(Press(x, y, S, 0.01 * S, 0.2))
    strat.next_press(presses)  # fits the map the count reads
    assert supporting(presses, strat.last_map) == 1 < SUPPORT
    twice = [*presses, Press(presses[4].x + 1e-4, presses[4].y, 1.6 * 1.3, 0.016, 0.2)]
    assert supporting(twice, strat.last_map) == 2


def test_the_benchmarks_one_false_alarm_on_uniform_tissue_is_gone():
    """gp-levelset-stop on ``uniform``, seed 8: it stopped after its 3 x 3 design on a
    21 % blob of one press and called it an inclusion (2026-12-22, the benchmark's only
    false alarm in 240 runs); the stop now waits for a second supporting press (17
    presses, nothing found)."""
    row = run_one("gp-levelset-stop", BY_NAME["uniform"], 8)
    assert row["presses"] > 9 and not row["found"] and row["false_inclusions"] == 0


def test_every_strategy_stays_within_area_and_budget():
    for name in ("random", "gp-uncertainty", "gp-ei"):
        assert len(synthetic_run(name, np.random.default_rng(9), budget=12)) == 12
    with pytest.raises(OptionError, match="unknown strategy"):
        make_strategy("grid-search", HALF, np.random.default_rng(0))


# ------------------------------------------------------------------ simulated
SMALL = PressSetup(grid=16, hold=0.03)


def test_a_fast_press_on_the_disc_is_stiffer_than_beside_it():
    """The 8.2x disc of single-d4-r8.2 under the 3 mm sphere: its centre reads at least 3x
    the healthy tissue 5 mm away (the footprint blurs it)."""
    ph = BY_NAME["single-d4-r8.2"]
    c = ph.truth(PATCH)[0]["centre_m"]
    presser = Presser(ph.map, SMALL, np.random.default_rng(0))
    on, off = presser.press(*c), presser.press(c[0], c[1] - 5e-3)
    assert on.stiffness > 3 * off.stiffness and off.stiffness > 0
    assert on.duration == pytest.approx(2 * 3.5e-3 / 0.05 + 0.03, abs=3e-3)
    with pytest.raises(ProtocolError, match="outside"):
        presser.press(7e-3, 0.0)


def test_a_benchmark_run_reports_every_metric():
    """...and its press log scores again to the same values without the physics."""
    row = run_one("gp-levelset", BY_NAME["single-d4-r8.2"], 0, SMALL, budget=10)
    assert row["presses"] == 10 and row["travel_m"] > 0 and row["simulated_time_s"] > 10 * 0.17
    for key in (
        "sensitivity",
        "specificity",
        "iou",
        "symmetric_difference_m2",
        "area_error",
        "localisation_error_m",
        "false_inclusions",
        "found",
    ):
        assert key in row
    assert row["found"] and row["localisation_error_m"] < 1.5e-3
    again = score_presses(
        [Press(*p) for p in row["press_log"]], BY_NAME["single-d4-r8.2"], 0, SMALL
    )
    assert again == {k: row[k] for k in again}


# ------------------------------------------------------------------ command
def test_bench_palpation_refuses_bad_input_with_one_line_and_no_file(tmp_path, capsys):
    out = tmp_path / "b.parquet"
    for argv in (
        ["--strategy", "nope"],
        ["--phantoms", "nope"],
        ["--seeds", "0"],
        ["--budget", "1"],
        ["--workers", "0"],
        ["--engine", "nope"],
    ):
        assert main(["bench-palpation", *argv, "--out", str(out)]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and "error" in err and "Traceback" not in err
    assert main(["bench-palpation", "--out", str(tmp_path / "b.csv")]) == 2
    assert not list(tmp_path.iterdir())


def test_bench_palpation_writes_one_row_per_run(tmp_path, capsys):
    """Two strategies, one phantom, one seed: two rows; the raster's first three presses
    travel from the patch centre to its corner (-6, -6) mm and on 1.5 mm twice."""
    import pyarrow.parquet as pq

    out = tmp_path / "b.parquet"
    argv = ["bench-palpation", "--strategy", "raster", "--strategy", "random"]
    argv += ["--phantoms", "uniform", "--seeds", "1", "--budget", "3", "--out", str(out)]
    assert main(argv) == 0
    assert json.loads(capsys.readouterr().out)["runs"] == 2
    rows = pq.read_table(out).to_pylist()
    assert [(r["in.strategy"], r["seed"], r["status"]) for r in rows] == [
        ("raster", 0, "ok"),
        ("random", 0, "ok"),
    ]
    assert all(r["out.presses"] == 3 and r["out.false_inclusions"] == 0 for r in rows)
    assert rows[0]["out.travel_m"] == pytest.approx(math.hypot(6e-3, 6e-3) + 3e-3, rel=1e-9)


def test_the_benchmark_on_worker_processes_writes_the_rows_it_writes_in_process(tmp_path):
    """Through the sweep engine's local processes: the same rows, in the same order, but
    for the wall time (and a run's host)."""
    import pyarrow.parquet as pq

    tables = {}
    for name, extra in (("one", []), ("two", ["--workers", "2"])):
        out = tmp_path / f"{name}.parquet"
        argv = ["bench-palpation", "--strategy", "random", "--phantoms", "uniform,single-d4-r8.2"]
        assert main([*argv, "--seeds", "1", "--budget", "4", *extra, "--out", str(out)]) == 0
        tables[name] = [
            {k: v for k, v in r.items() if k != "wall_time_s"}
            for r in pq.read_table(out).to_pylist()
        ]
    assert tables["one"] == tables["two"] and len(tables["one"]) == 2
    assert [r["in.phantom"] for r in tables["two"]] == ["uniform", "single-d4-r8.2"]
