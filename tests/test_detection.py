"""Stiffness maps and inclusion detection: the footprint's moment, moments on synthetic
maps, and the acceptance scan (a 4 mm disc in the 20 x 20 mm liver, with sensor noise).

The acceptance scan (the default of ``tissuesim scan``, docs/inclusions.md): the
kinematic indenter presses a 3 mm sphere 3 mm deep at 750 mm/min, held 0.2 s, at 9 x 9
points 1.5 mm apart (12 x 12 mm around the centre), into the Table 4.6 liver on 32 x 32
nodes; the sensor is the thesis's (2.5 mN resolution, noise of one step). The disc: 4 mm
across, 8.2 times stiffer (Zhang et al. 2020), at (2.2, -0.8) mm, 0.5 mm edge. Each scan
runs once without noise; :func:`tissuesim.scan.remeasure` then reads it through 20 noise
realisations (exactly what 20 noisy runs record: tests/test_scan.py checks it).
"""

import math

import numpy as np
import pytest
from scipy.integrate import quad

from tissuesim import detection, library, scene
from tissuesim.detection import StiffnessMap
from tissuesim.indenters import Indenter
from tissuesim.plotting import plot_stiffness_map
from tissuesim.scan import IDEAL_SENSOR, THESIS_SENSOR, RasterScan, remeasure, run_raster
from tissuesim.tissue import GridSpec
from tissuesim.tissue.maps import TissueMap
from tissuesim.tissue.regions import Disc

LIVER = library.get("beef-liver-nonlinear-specific").specific_params()  # Table 4.6
GRID = GridSpec(32, 32, 0.02 / 32)
PROBE = Indenter("sphere", 0.003)
DISC = Disc(
    stiffness_scale=8.2,
    center=(2.2e-3, -0.8e-3),
    radius=2e-3,
    transition=5e-4,
    name="disc",
    source="Zhang et al. 2020",
)
SEEDS = range(20)


def scan(tissue_map):
    spec = scene.SceneSpec(arm="mocap", indenter=PROBE, grid=GRID)
    return run_raster(RasterScan(spec, tissue_map, sensor=IDEAL_SENSOR))


@pytest.fixture(scope="module")
def disc_scan():
    tissue_map = TissueMap(LIVER, (DISC,))
    return scan(tissue_map), tissue_map


@pytest.fixture(scope="module")
def uniform_scan():
    return scan(TissueMap.uniform(LIVER))


# ------------------------------------------------------------- footprint
def _liver_force(u):
    """Specific force [N/m^2] of all the liver's springs at depth u [m] (unrelaxed)."""
    p = LIVER
    return sum(
        k * u * math.exp(a * u) for k, a in ((p.k0, p.kappa0), (p.k1, p.kappa1), (p.k2, p.kappa2))
    )


@pytest.mark.parametrize("law", ["linear", "liver"])
def test_the_sphere_footprint_moment_comes_from_the_ramp_alone(law):
    """Each node under a sphere of radius R pressed to d carries f(d - h(r)); the footprint's
    per-axis moment, ``int r^2 w 2 pi r dr / (2 int w 2 pi r dr)``, computed by direct
    quadrature over r (the reference), equals the one recovered from the force-depth curve
    F(d) alone, for a linear law and for the liver's exponential one (achieved 3.4e-4 and
    3.6e-4 relative with 400 ramp samples, from the fit of F's end; bound 1e-3)."""
    R, d0 = 3e-3, 2.5e-3
    f = (lambda u: 1e3 * u) if law == "linear" else _liver_force

    def w(r, d):
        u = d - (R - math.sqrt(R * R - r * r))
        return f(u) if u > 0 else 0.0

    def a(d):
        return math.sqrt(max(2 * R * d - d * d, 0.0))

    def F(d):
        return quad(lambda r: w(r, d) * 2 * math.pi * r, 0, a(d), epsabs=0, epsrel=1e-12)[0]

    M2 = quad(lambda r: r * r * w(r, d0) * 2 * math.pi * r, 0, a(d0), epsabs=0, epsrel=1e-12)[0]
    reference = M2 / (2 * F(d0))
    d = np.linspace(0.0, d0, 400)
    got = detection.footprint_variance_sphere(d, np.array([F(x) for x in d]), R)
    assert got == pytest.approx(reference, rel=1e-3)


# ------------------------------------------------------------ synthetic maps
def _blurred_disc(xy, centre, radius, sigma, amplitude, n=160):
    """A uniform disc convolved with an isotropic Gaussian footprint (numerically)."""
    g = np.linspace(-radius, radius, n)
    gx, gy = np.meshgrid(g, g)
    inside = gx**2 + gy**2 <= radius**2
    px, py = gx[inside] + centre[0], gy[inside] + centre[1]
    cell = (g[1] - g[0]) ** 2
    r2 = (xy[:, 0:1] - px) ** 2 + (xy[:, 1:2] - py) ** 2
    return amplitude * cell * np.exp(-r2 / (2 * sigma**2)).sum(axis=1) / (2 * math.pi * sigma**2)


def _map(values, spacing, cols, noise=0.0, fp=None):
    xs = (np.arange(cols) - (cols - 1) / 2) * spacing
    gx, gy = np.meshgrid(xs, xs)
    S = 1.0 + values(np.column_stack([gx.ravel(), gy.ravel()]))
    return StiffnessMap(
        gx.ravel(),
        gy.ravel(),
        S,
        np.full(S.size, noise),
        np.ones(S.size),
        S,
        (cols, cols),
        (spacing, spacing),
        fp,
    )


def test_moments_undo_the_footprint_of_a_synthetic_map():
    """A 2 mm disc of contrast 4 blurred by a 1.1 mm footprint, sampled every 1 mm: the
    centre and area come back from the moments (achieved 1.4e-8 m and 0.06 %; bounds 1e-6 m
    and 1 %), and so do the contrast and the semi-axes (achieved 0.06 % and 0.03 %)."""
    sigma, centre = 1.1e-3, (0.7e-3, -0.4e-3)
    m = _map(lambda xy: _blurred_disc(xy, centre, 2e-3, sigma, 4.0), 1e-3, 21, fp=sigma**2)
    det = detection.detect(m)
    assert det.found and not det.touches_edge
    assert math.dist(det.centre, centre) <= 1e-6
    assert det.area == pytest.approx(math.pi * 4e-6, rel=0.01)
    assert det.contrast == pytest.approx(4.0, rel=0.01)
    assert det.semi_axes == pytest.approx((2e-3, 2e-3), rel=0.01)


def test_pure_noise_is_never_an_inclusion():
    """Gaussian noise of 2 % on a flat 9 x 9 map, 200 seeds: no detection at the 6-sigma
    threshold (the largest peak seen: 3.7 sigma)."""
    rng = np.random.default_rng(11)
    peaks = []
    for _ in range(200):
        noise = rng.standard_normal(81) * 0.02
        det = detection.detect(_map(lambda xy, e=noise: e, 1e-3, 9, noise=0.02))
        assert not det.found
        peaks.append(det.z_peak)
    assert max(peaks) < detection.THRESHOLD


# ------------------------------------------------------ the acceptance scan
def test_the_scan_finds_the_disc_within_a_spacing_and_its_area_within_30_percent(disc_scan):
    """With the thesis's sensor noise, 20 realisations: the centre is within one spacing
    (1.5 mm) and the area within 30 % every time (achieved: centre within 0.035 mm, area
    -9.4 % .. +12.6 %, contrast-to-noise ratio at least 110; without noise the area is
    +2.5 % off and the estimated stiffness excess 7.05 for the true 7.2)."""
    result, truth = disc_scan
    errors, areas = [], []
    for seed in SEEDS:
        r = remeasure(result, THESIS_SENSOR, seed)
        det = detection.detect(r.map)
        cmp = detection.compare(det, r.map, truth, GRID)
        assert det.found and det.confidence > 0.999
        errors.append(cmp["localisation_error_m"])
        areas.append(cmp["area_error_fraction"])
        assert cmp["cnr"] > 50
    assert max(errors) <= 1.5e-3 / 10  # a tenth of the spacing
    assert max(np.abs(areas)) <= 0.15  # half the 30 %
    ideal = detection.detect(result.map)
    assert ideal.contrast == pytest.approx(8.2 - 1, rel=0.05)


def test_a_uniform_patch_shows_no_inclusion_over_20_seeds(uniform_scan):
    """No false positive: the same scan of the uniform liver, 20 noise realisations, never
    detects anything (the largest peak: 3.3 sigma against the threshold of 6); without
    noise the map's own ripple (the probe over the discrete grid, the neighbours' faint
    dents) spans 1.05 % of the stiffness."""
    for seed in SEEDS:
        det = detection.detect(remeasure(uniform_scan, THESIS_SENSOR, seed).map)
        assert not det.found and det.z_peak < detection.THRESHOLD
    assert np.ptp(detection.contrast(uniform_scan.map)) < 0.02
    assert not detection.detect(uniform_scan.map).found


def test_the_map_knows_its_truth_and_writes_it_out(disc_scan, tmp_path):
    """The CSV columns carry SI units; the true stiffness ratio at the disc's centre point is
    the map's 8.2 and 1 far away; the heat map is a PNG."""
    result, truth = disc_scan
    det = detection.detect(result.map)
    table = detection.map_table(result.map, det, truth, GRID)
    assert {"x_m", "y_m", "stiffness_N_per_m", "contrast", "detected", "true_ratio"} <= set(table)
    near = np.argmin(np.hypot(table["x_m"] - 2.2e-3, table["y_m"] + 0.8e-3))
    assert table["true_ratio"][near] > 7 and table["true_ratio"][0] == 1.0
    assert table["detected"][near] == 1.0 and table["detected"][0] == 0.0
    plot_stiffness_map(tmp_path / "m.png", result.map, det, truth, GRID.size)
    assert (tmp_path / "m.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_local_parameters_scale_with_the_inclusion():
    """Kelvin-Voigt fits (tissuesim.fit) of two presses on the liver, one over a large 3x
    region that holds the whole footprint: the fitted spring triples (the force curve
    is exactly 3 times the background's; achieved 3 to 3e-12 with an ideal sensor), the
    damper the data cannot see (an elastic-looking 0.2 s hold) is undetermined: NaN."""
    big = Disc(stiffness_scale=3.0, center=(3.5e-3, 0.0), radius=3.5e-3)  # footprint: 3 mm
    spec = scene.SceneSpec(arm="mocap", indenter=PROBE, grid=GRID)
    r = run_raster(
        RasterScan(
            spec, TissueMap(LIVER, (big,)), cols=2, rows=1, spacing=7e-3, sensor=IDEAL_SENSOR
        )
    )
    params = detection.local_parameters(r.curves, "kelvin-voigt")
    assert params["k"][1] / params["k"][0] == pytest.approx(3.0, rel=1e-3)
    assert np.all(np.isnan(params["b"]))
    assert np.all(params["rmse_fraction"] < 0.5)
    partial = detection.local_parameters([None, r.curves[1]], "kelvin-voigt")
    assert np.isnan(partial["k"][0]) and partial["k"][1] == pytest.approx(params["k"][1])
