"""Population identification: specimens fitted alone and pooled by material, on synthetic
Kelvin-Voigt specimens (known parameters) and on five measured Ecoflex specimens."""

import statistics
from pathlib import Path

import numpy as np
import pytest

from tissuesim import population
from tissuesim.sweep import SpecError, SweepFolder, load, run_sweep
from tissuesim.sweep.worker import execute

DATA = Path(__file__).parent / "data" / "ecoflex-specimens"
# synthetic specimens: Kelvin-Voigt (k [N/m], b [N s/m]) under one ramp-hold history
TRUE = {
    "synthetic-a": {"a1": (1000.0, 200.0), "a2": (1100.0, 240.0), "a3": (1300.0, 260.0)},
    "synthetic-b": {"b1": (400.0, 50.0), "b2": (450.0, 40.0)},
}
NOISE = 0.005  # of each curve's peak force, Gaussian, seeded
V, DEPTH, DT = 2e-3, 2e-3, 0.01  # [m/s], [m], [s]: 1 s ramp to 2 mm, then 1 s held


def _write_specimen(path: Path, k: float, b: float, rng) -> None:
    t = np.round(np.arange(0.0, 2.0 + DT / 2, DT), 10)
    x = np.minimum(V * t, DEPTH)
    xdot = np.where((t > 0) & (t <= DEPTH / V + 1e-12), V, 0.0)
    f = k * x + b * xdot  # F = k u + b du/dt (thesis Eq. 1.5)
    f += rng.normal(0.0, NOISE * f.max(), f.size)
    rows = "".join(f"{a:.17g},{c:.17g},{d:.17g}\n" for a, c, d in zip(t, x, f, strict=True))
    path.write_text("time_s,depth_m,force_N\n" + rows)


class InProcess:
    """Runs each task in this process: the fits, not the engines, are tested here (the
    engines run populations in test_sweep_ray.py)."""

    name, workers = "in-process", 1

    def run(self, tasks, done):
        for task in tasks:
            done(task, execute(task))


@pytest.fixture(scope="module")
def fitted(tmp_path_factory):
    """One population sweep: the synthetic materials and the measured Ecoflex ones,
    Kelvin-Voigt. Returns (rows, summary, spec)."""
    tmp = tmp_path_factory.mktemp("population")
    rng = np.random.default_rng(20261214)
    lines = [
        "seed = 0",
        "[population]",
        'model = "kelvin-voigt"',
        "starts = 2",
        "[population.materials]",
    ]
    for material, specimens in TRUE.items():
        for name, (k, b) in specimens.items():
            _write_specimen(tmp / f"{name}.csv", k, b, rng)
        lines.append(f'"{material}" = ["{material[-1]}*.csv"]')
    lines += [
        f'"ecoflex-00-30" = ["{DATA}/EF30_0T_A*.csv"]',
        f'"ecoflex-00-10" = ["{DATA}/EF10_0T_A*.csv"]',
    ]
    (tmp / "population.toml").write_text("\n".join(lines) + "\n")
    spec = load(tmp / "population.toml")
    summary = run_sweep(list(spec.tasks), InProcess(), SweepFolder(tmp / "out"), spec.text, {})
    return summary.rows, population.summarise(summary.rows), spec


def test_every_specimen_alone_and_every_material_pooled_is_one_fit(fitted):
    rows, _, spec = fitted
    assert all(r["status"] == "ok" for r in rows)
    kinds = [(r["in.material"], r["in.fit"]) for r in rows]
    assert sorted(kinds) == sorted(
        [("synthetic-a", "specimen")] * 3
        + [("synthetic-b", "specimen")] * 2
        + [("ecoflex-00-30", "specimen")] * 3
        + [("ecoflex-00-10", "specimen")] * 2
        + [(m, "pooled") for m in ("synthetic-a", "synthetic-b", "ecoflex-00-30", "ecoflex-00-10")]
    )
    pooled = next(r for r in rows if r["in.fit"] == "pooled" and r["in.material"] == "synthetic-a")
    assert pooled["in.specimens"] == ["a1", "a2", "a3"] and len(pooled["in.sha256"]) == 3


def test_each_specimen_alone_recovers_its_own_parameters(fitted):
    _, summary, _ = fitted
    for material, specimens in TRUE.items():
        fits = summary["kelvin-voigt"][material]["by_specimen"]
        for name, (k, b) in specimens.items():
            p = fits[name]["params"]
            assert p["k"] == pytest.approx(k, rel=0.01)  # achieved <= 0.05 % at 0.5 % noise
            assert p["b"] == pytest.approx(b, rel=0.05)  # achieved <= 0.5 %
            assert fits[name]["undetermined"] == []  # the hold separates k from b


def test_pooled_parameters_are_the_peak_weighted_mean_of_the_specimens(fitted):
    """Kelvin-Voigt is linear in (k, b); with one depth history for all specimens, the
    pooled least-squares optimum is the mean of the specimens' optima weighted as the
    fit weights their curves (1 / peak^2: residuals divided by each curve's peak,
    the documented ``wls`` cost)."""
    rows, summary, spec = fitted
    for material in TRUE:
        m = summary["kelvin-voigt"][material]
        peaks = {
            r["in.specimen"]: r
            for r in rows
            if r["in.fit"] == "specimen" and r["in.material"] == material
        }
        w = np.array([1.0 / _peak(r, spec.path.parent) ** 2 for r in peaks.values()])
        for p in ("k", "b"):
            own = np.array([m["by_specimen"][n]["params"][p] for n in peaks])
            # achieved 2e-12 relative; bound 1e-9
            assert m["pooled"]["params"][p] == pytest.approx((w @ own) / w.sum(), rel=1e-9)


def _peak(row: dict, base: Path) -> float:
    """Largest measured force [N] of a specimen's curve, read again from its file."""
    from tissuesim.curves import read_curve

    return float(np.max(np.abs(read_curve(base / row["in.curves"][0]).f)))


def test_the_spread_is_the_sample_statistics_of_the_specimens_own_values(fitted):
    _, summary, _ = fitted
    for material, m in summary["kelvin-voigt"].items():
        for p, s in m["spread"].items():
            own = np.array([f["params"][p] for f in m["by_specimen"].values()])
            assert s["n"] == own.size and s["mean"] == pytest.approx(own.mean(), rel=1e-12)
            assert s["sd"] == pytest.approx(own.std(ddof=1), rel=1e-12)
            assert (s["min"], s["max"]) == (own.min(), own.max())
            assert s["cv"] == pytest.approx(own.std(ddof=1) / own.mean(), rel=1e-12), material


def test_no_specimen_is_fitted_better_by_the_pooled_set_than_by_its_own(fitted):
    _, summary, _ = fitted
    for m in summary["kelvin-voigt"].values():
        for name, f in m["by_specimen"].items():
            # its own fit is its optimum; the pooled set is one candidate among all
            assert f["pooled_rmse_fraction_of_peak"] >= f["rmse_fraction_of_peak"] * (1 - 1e-7), (
                name
            )


def test_the_two_measured_ecoflex_materials_differ_far_more_than_their_specimens(fitted):
    _, summary, _ = fitted
    stiff, soft = (summary["kelvin-voigt"][m] for m in ("ecoflex-00-30", "ecoflex-00-10"))
    assert (stiff["specimens"], soft["specimens"]) == (3, 2)
    k30, k10 = stiff["pooled"]["params"]["k"], soft["pooled"]["params"]["k"]
    # measured (Dawood et al., 10 mm/min, first 3.8 mm): 7165 and 3850 N/m, ratio 0.537
    assert k10 / k30 == pytest.approx(0.537, abs=0.01)
    for m in (stiff, soft):
        assert m["spread"]["k"]["cv"] < 0.02  # achieved 0.68 % and 0.07 %
        assert m["spread"]["k"]["min"] <= m["pooled"]["params"]["k"] <= m["spread"]["k"]["max"]
        # a linear spring misses the silicone's stiffening: about 2 % of peak, honestly shown
        assert 0.01 < m["pooled"]["rmse_fraction_of_peak"] < 0.04  # achieved 2.25 %, 2.22 %
        assert m["pooled"]["undetermined"] == ["b"]  # a ramp without a hold cannot tell b


@pytest.mark.parametrize(
    ("materials", "message"),
    [
        ('"m" = ["missing.csv"]', "no such curve file"),
        ('"m" = ["nothing*.csv"]', "matches no file"),
        ('"m" = [1]', "is not a file name"),
        ('"m" = []', "a list of curve files"),
        ('"m" = [{specimen = "x"}]', "specimen = "),
    ],
)
def test_a_malformed_population_is_one_clear_error(tmp_path, materials, message):
    (tmp_path / "p.toml").write_text(f"[population]\n[population.materials]\n{materials}\n")
    with pytest.raises(SpecError, match=message):
        load(tmp_path / "p.toml")


def test_a_specimen_of_several_curves_is_one_specimen(tmp_path):
    for name in ("r1.csv", "r2.csv", "s.csv"):
        _write_specimen(tmp_path / name, 1000.0, 200.0, np.random.default_rng(0))
    (tmp_path / "p.toml").write_text(
        '[population]\nmodel = ["kelvin-voigt", "maxwell"]\n[population.materials]\n'
        '"m" = [{specimen = "R", curves = ["r1.csv", "r2.csv"]}, "s.csv"]\n'
    )
    tasks = load(tmp_path / "p.toml").tasks
    assert [(t.inputs["fit"], t.inputs["specimen"], t.inputs["curves"]) for t in tasks[:3]] == [
        ("specimen", "R", ["r1.csv", "r2.csv"]),
        ("specimen", "s", ["s.csv"]),
        ("pooled", None, ["r1.csv", "r2.csv", "s.csv"]),
    ]
    assert tasks[2].inputs["specimens"] == ["R", "R", "s"] and len(tasks) == 6
    assert statistics.mode(t.inputs["model"] for t in tasks[3:]) == "maxwell"
