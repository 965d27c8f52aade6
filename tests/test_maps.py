"""Tissue maps: uniform = today's grid, the buried inclusion's limits and series, shapes, files."""

import math

import numpy as np
import pytest
from scipy.optimize import brentq

from tissuesim import library, protocols, scene
from tissuesim.errors import TissueMapError
from tissuesim.indenters import Indenter
from tissuesim.palpation import Palpation, palpate
from tissuesim.rheology import NonlinearWiechert, Wiechert
from tissuesim.rheology.elements import kernel_params
from tissuesim.simulate import simulate
from tissuesim.tissue import GridSpec, map_file, mixing
from tissuesim.tissue.base import cell_network
from tissuesim.tissue.maps import TissueMap
from tissuesim.tissue.regions import Disc, Ellipse, Image, Polygon, read_image

LIVER = library.get("beef-liver-nonlinear-specific").specific_params()  # Table 4.6
LINEAR = library.get("beef-liver-A").specific_params()  # Table 4.3 row A, linear Wiechert
GRID = GridSpec(16, 16, 0.02 / 16)
FIELDS = ("k0", "kappa0", "b0", "k", "kappa", "b", "delta")


def arrays(net):
    return {f: getattr(net, f) for f in FIELDS}


def node_params(net, j, area):
    """Node ``j``'s element back in specific (per m^2) terms, as a dict of floats."""
    one = net.select(j)
    return {
        "k0": one.k0[0] / area,
        "kappa0": one.kappa0[0],
        "k": one.k[:, 0] / area,
        "kappa": one.kappa[:, 0],
        "b": one.b[:, 0] / area,
    }


# ------------------------------------------------------------ uniform = grid
def test_a_map_without_regions_is_the_uniform_grid_bit_for_bit():
    expected = arrays(cell_network(GRID, LIVER))
    outside = Disc(stiffness_scale=8.0, center=(0.05, 0.05), radius=1e-3)  # off the patch
    for tissue_map in (TissueMap.uniform(LIVER), TissueMap(LIVER, (outside,))):
        got = arrays(tissue_map.network(GRID))
        assert all(np.array_equal(got[f], expected[f]) for f in FIELDS)


def test_a_palpation_of_a_uniform_map_is_the_uniform_palpation_bit_for_bit():
    """The same job through the session with the specific parameters and with a map's
    per-node network: identical forces at every sample (and a scale-1 region changes
    them by rounding only: achieved 3.7e-16 of peak; bound 1e-12)."""
    spec = scene.SceneSpec(arm="mocap", indenter=Indenter("sphere", 0.005), grid=GRID)
    h = protocols.ramp_hold(3e-3, 750e-3 / 60, 0.1, 1e-3)
    plain = palpate(Palpation(spec, LIVER, h))["force_N"]
    mapped = palpate(Palpation(spec, TissueMap.uniform(LIVER).network(GRID), h))["force_N"]
    assert np.array_equal(plain, mapped)
    unit = TissueMap(LIVER, (Disc(stiffness_scale=1.0, radius=4e-3, transition=1e-3, depth=5e-3),))
    scaled = palpate(Palpation(spec, unit.network(GRID), h))["force_N"]
    assert np.abs(scaled - plain).max() <= 1e-12 * plain.max()


# ------------------------------------------------------- burial and limits
def test_an_inclusion_at_the_surface_is_its_own_element_and_one_at_the_bottom_is_healthy():
    """Limits of the series approximation, exactly: a full-column inclusion at the surface
    is the inclusion's element (here a library tissue, Table 4.5's, and a scale); one at
    or below the column's bottom (the grid's 20 mm) leaves the healthy element."""
    other = library.get("beef-liver-nonlinear-rampstep").specific_params()  # Table 4.5
    inside = GRID.centre_node()
    area = GRID.cell_area
    for element, region in (
        (other, Disc(tissue=other, radius=5e-3)),
        (
            LIVER.replace(
                k0=8.2 * LIVER.k0,
                k1=8.2 * LIVER.k1,
                k2=8.2 * LIVER.k2,
                b1=8.2 * LIVER.b1,
                b2=8.2 * LIVER.b2,
            ),
            Disc(stiffness_scale=8.2, radius=5e-3),
        ),
    ):
        got = node_params(TissueMap(LIVER, (region,)).network(GRID), inside, area)
        want = element.as_dict()
        assert got["k0"] == pytest.approx(want["k0"], rel=1e-15)
        assert got["kappa0"] == want["kappa0"]
        assert got["k"] == pytest.approx([want["k1"], want["k2"]], rel=1e-15)
        assert list(got["kappa"]) == [want["kappa1"], want["kappa2"]]
        assert got["b"] == pytest.approx([want["b1"], want["b2"]], rel=1e-15)
    healthy = arrays(cell_network(GRID, LIVER))
    for depth in (GRID.thickness, 0.05):
        deep = TissueMap(LIVER, (Disc(stiffness_scale=8.2, radius=5e-3, depth=depth),))
        got = arrays(deep.network(GRID))
        assert all(np.array_equal(got[f], healthy[f]) for f in FIELDS)


@pytest.mark.parametrize("depth", [2e-3, 5e-3, 10e-3, 15e-3])
def test_a_buried_linear_inclusion_is_the_series_of_the_two_columns(depth):
    """Linear springs and dampers: the compliances of the healthy cover (fraction
    depth / L) and the inclusion (the rest of the column) add, ``1 / k = beta / k_h +
    (1 - beta) / k_i``; for a scaled inclusion the whole element is the base times
    ``1 / (beta + (1 - beta) / s)``, so its force under any history is too (achieved
    9e-16 relative; bound 1e-12)."""
    s = 5.0
    beta = depth / GRID.thickness
    tissue_map = TissueMap(LINEAR, (Disc(stiffness_scale=s, radius=5e-3, depth=depth),))
    got = node_params(tissue_map.network(GRID), GRID.centre_node(), GRID.cell_area)
    factor = 1.0 / (beta + (1.0 - beta) / s)
    p = LINEAR.as_dict()
    assert got["k0"] == pytest.approx(factor * p["k0"], rel=1e-14)
    assert got["k"] == pytest.approx([factor * p["k1"], factor * p["k2"]], rel=1e-14)
    assert got["b"] == pytest.approx([factor * p["b1"], factor * p["b2"]], rel=1e-14)
    assert np.all(got["kappa"] == 0) and got["kappa0"] == 0  # stays linear, exactly
    h = protocols.ramp_hold(4e-3, 750e-3 / 60, 2.0, 1e-3)
    node = Wiechert(k0=got["k0"], k1=got["k"][0], k2=got["k"][1], b1=got["b"][0], b2=got["b"][1])
    assert simulate(node, h).force == pytest.approx(factor * simulate(LINEAR, h).force, rel=1e-12)


def _exact_series(kh, ah, ki, ai, beta, d):
    """Force [N] of two progressive springs in series (healthy sub-column of fraction beta,
    inclusion the rest), solved directly (the reference; not the map's code path)."""

    def f(k, a, x):
        return k * x * math.exp(a * x)

    dh = brentq(
        lambda x: f(kh / beta, ah / beta, x) - f(ki / (1 - beta), ai / (1 - beta), d - x),
        0.0,
        d,
        xtol=1e-18,
    )
    return f(kh / beta, ah / beta, dh)


@pytest.mark.parametrize(("scale", "depth", "bound"), [(3.0, 10e-3, 0.09), (8.2, 5e-3, 0.29)])
def test_a_buried_progressive_spring_matches_the_exact_series_at_both_ends(scale, depth, bound):
    """The liver's equilibrium spring (Table 4.6, kappa0 = 909.9 /m) under a buried stiff
    inclusion against the exact static series of the two sub-columns: the stiffness at
    small deformation and the force at the 4 mm calibration depth agree (achieved 1e-16
    and 3e-15; at 10 um 0.19 % and 0.99 %: the exponents differ), and the force in between
    stays below the series within the stated error (achieved 6.6 % for 3x with half the
    column healthy, 24.0 % for 8.2x with a quarter; bounds 9 % and 29 %)."""
    beta = depth / GRID.thickness
    tissue_map = TissueMap(LIVER, (Disc(stiffness_scale=scale, radius=5e-3, depth=depth),))
    got = node_params(tissue_map.network(GRID), GRID.centre_node(), GRID.cell_area)
    kh, a = LIVER.k0, LIVER.kappa0
    K = 1.0 / (beta / kh + (1 - beta) / (scale * kh))
    assert got["k0"] == pytest.approx(K, rel=1e-13)
    d = np.linspace(1e-5, mixing.CALIBRATION_DEPTH, 60)
    exact = np.array([_exact_series(kh, a, scale * kh, a, beta, x) for x in d])
    model = got["k0"] * d * np.exp(got["kappa0"] * d)
    rel = model / exact - 1
    assert abs(rel[-1]) <= 1e-12
    assert abs(rel[0]) <= 2e-3 * scale  # first order in d: kappa's difference x 10 um
    assert rel.min() >= -bound and rel.max() <= 1e-12


def test_a_partly_covered_cell_is_the_two_elements_side_by_side():
    """A node on a region's boundary (weight one half) carries half of each element in
    parallel: springs and dampers are the means, and the exponents are matched to first
    order, so the spring's force is the two halves' sum to second order in the depth
    (achieved 8e-7 relative at 10 um; bound 2e-6) with Table 4.5's exponents on Table
    4.6's."""
    other = library.get("beef-liver-nonlinear-rampstep").specific_params()  # Table 4.5
    xy = GRID.node_xy()
    j = GRID.centre_node()
    edge = Disc(
        tissue=other,
        center=tuple(xy[j] + [2 * GRID.cell, 0.0]),
        radius=2 * GRID.cell,
        transition=GRID.cell,
    )
    assert edge.weight(xy[j : j + 1], GRID.size)[0] == 0.5
    got = node_params(TissueMap(LIVER, (edge,)).network(GRID), j, GRID.cell_area)
    a, b = LIVER.as_dict(), other.as_dict()
    assert got["k0"] == pytest.approx(0.5 * (a["k0"] + b["k0"]), rel=1e-15)
    assert got["b"] == pytest.approx(
        [0.5 * (a["b1"] + b["b1"]), 0.5 * (a["b2"] + b["b2"])], rel=1e-15
    )
    d = 1e-5

    def f(k, kappa):
        return k * d * math.exp(kappa * d)

    half_each = 0.5 * (f(a["k0"], a["kappa0"]) + f(b["k0"], b["kappa0"]))
    assert f(got["k0"], got["kappa0"]) == pytest.approx(half_each, rel=2e-6)


def test_the_map_combines_regions_in_order_and_reaches_the_kernel_per_node():
    """A later region covers an earlier one; the kernel gets a map's parameters one set per
    node, in node order (contiguous: its vectorised pass reads them without gathers; the
    cost against a uniform grid is measured by scripts/bench_env.py), and a uniform map
    one set."""
    grid = GridSpec(64, 64, 0.02 / 64)
    first = Disc(stiffness_scale=2.0, radius=6e-3)
    second = Disc(stiffness_scale=5.0, radius=2e-3)
    net = TissueMap(LIVER, (first, second)).network(grid)
    c = grid.centre_node()
    assert net.k0[c] == pytest.approx(5.0 * LIVER.k0 * grid.cell_area, rel=1e-15)
    ring = np.argmin(np.abs(np.linalg.norm(grid.node_xy(), axis=1) - 4e-3))
    assert net.k0[ring] == pytest.approx(2.0 * LIVER.k0 * grid.cell_area, rel=1e-15)
    sharp = TissueMap(LIVER, (Disc(stiffness_scale=5.0, radius=2e-3),)).network(grid)
    pe, _, pid, _ = kernel_params(sharp)
    assert pe.shape[1] == grid.n and np.array_equal(pid, np.arange(grid.n))
    assert np.array_equal(pe[0], sharp.k0)
    uniform = TissueMap(LIVER, ()).network(grid)
    assert kernel_params(uniform)[0].shape[1] == 1


# ------------------------------------------------------------------ shapes
def test_a_smooth_transition_keeps_the_region_s_area():
    """The smoothstep is antisymmetric about the boundary, so a straight edge keeps its
    area exactly and a disc of radius r gains only ``2 pi int (w - H) x dx = pi t^2 / 20``
    (t the transition; 0.56 % at t = r / 3): the summed weight of a fine grid is that
    (achieved 2e-8 relative on 512 x 512 nodes; bound 1e-6). The weight is one half on
    the boundary and monotone across it."""
    grid = GridSpec(512, 512, 0.02 / 512)
    r, t = 3e-3, 1e-3
    disc = Disc(stiffness_scale=2.0, center=(1e-3, -2e-3), radius=r, transition=t)
    w = disc.weight(grid.node_xy(), grid.size)
    assert w.sum() * grid.cell_area == pytest.approx(math.pi * (r * r + t * t / 20), rel=1e-6)
    r = np.linspace(0.0, 6e-3, 601)
    line = disc.weight(np.column_stack([1e-3 + r, np.full_like(r, -2e-3)]), grid.size)
    assert line[300] == pytest.approx(0.5, abs=1e-12)
    assert np.all(np.diff(line) <= 0) and line[0] == 1 and line[-1] == 0


def test_the_shapes_agree_where_they_describe_the_same_region():
    """An ellipse with equal axes is a disc; a square polygon holds what lies inside it;
    a polygon's centroid and area are the shoelace ones; a region can be an image."""
    xy = GridSpec(64, 64, 0.02 / 64).node_xy()
    patch = (0.02, 0.02)
    disc = Disc(stiffness_scale=2.0, center=(1e-3, 1e-3), radius=3e-3)
    ell = Ellipse(stiffness_scale=2.0, center=(1e-3, 1e-3), semi_axes=(3e-3, 3e-3), angle=0.7)
    assert np.array_equal(disc.weight(xy, patch), ell.weight(xy, patch))
    square = Polygon(
        stiffness_scale=2.0, vertices=((-2e-3, -2e-3), (4e-3, -2e-3), (4e-3, 4e-3), (-2e-3, 4e-3))
    )
    inside = (xy[:, 0] > -2e-3) & (xy[:, 0] < 4e-3) & (xy[:, 1] > -2e-3) & (xy[:, 1] < 4e-3)
    assert np.array_equal(square.weight(xy, patch) == 1, inside)
    centre, area = square.geometry(patch)
    assert centre == pytest.approx([1e-3, 1e-3]) and area == pytest.approx(36e-6)
    tri = Polygon(stiffness_scale=2.0, vertices=((0, 0), (3e-3, 0), (0, 3e-3)))
    assert tri.geometry(patch)[0] == pytest.approx([1e-3, 1e-3])
    with pytest.raises(TissueMapError, match="3 vertices"):
        Polygon(stiffness_scale=2.0, vertices=((0, 0), (1e-3, 0)))


def test_an_image_region_is_read_from_png_and_npy_the_right_way_up(tmp_path):
    """A white square in the top-left quarter of a dark image covers the patch's (-x, +y)
    quarter, from a PNG (matplotlib's reader, luminance) or a .npy array."""
    import matplotlib.image

    img = np.zeros((40, 40))
    img[:20, :20] = 1.0
    np.save(tmp_path / "q.npy", img)
    matplotlib.image.imsave(tmp_path / "q.png", np.dstack([img] * 3))
    xy = np.array([[-5e-3, 5e-3], [5e-3, 5e-3], [-5e-3, -5e-3], [5e-3, -5e-3]])
    for name in ("q.npy", "q.png"):
        region = Image(stiffness_scale=2.0, values=read_image(tmp_path / name))
        assert region.weight(xy, (0.02, 0.02)) == pytest.approx([1, 0, 0, 0], abs=1e-6)
        centre, area = region.geometry((0.02, 0.02))
        assert centre == pytest.approx([-5e-3, 5e-3]) and area == pytest.approx(1e-4)


# -------------------------------------------------------------------- files
def test_the_shipped_examples_load_with_their_sources():
    for name in ("liver-metastasis", "liver-lesions"):
        tissue_map = map_file.load(name)
        assert tissue_map.base_name == "beef-liver-nonlinear-specific"
        assert all(r.source for r in tissue_map.regions)
    met = map_file.load("liver-metastasis").regions[0]
    assert isinstance(met, Disc) and met.radius == pytest.approx(2e-3)
    assert met.stiffness_scale == pytest.approx((3.29 / 1.15) ** 2, abs=0.02)  # 8.18: Zhang 2020


def _write(tmp_path, body: str):
    path = tmp_path / "m.toml"
    path.write_text('base = "beef-liver-nonlinear-specific"\n' + body)
    return path


@pytest.mark.parametrize(
    ("body", "message"),
    [
        (
            '[[region]]\nshape = "disc"\ncenter = ["0mm", "0mm"]\n'
            "radius = 2\nstiffness_scale = 2\n",
            "with its unit",
        ),
        ('[[region]]\nshape = "blob"\n', "'shape' must be one of"),
        (
            '[[region]]\nshape = "disc"\ncenter = ["0mm", "0mm"]\nradius = "2mm"\n',
            "either a tissue or a stiffness_scale",
        ),
        (
            '[[region]]\nshape = "disc"\ncenter = ["0mm", "0mm"]\nradius = "2mm"\n'
            'tissue = "beef-liver-A"\n',
            "must be of the base's model",
        ),
        (
            '[[region]]\nshape = "disc"\ncenter = ["0mm", "0mm"]\nradius = "2mm"\ncolour = 1\n',
            "unknown key 'colour'",
        ),
        ('[[region]]\nshape = "disc"\nradius = "2mm"\nstiffness_scale = 2\n', "missing 'center'"),
        (
            '[[region]]\nshape = "disc"\ncenter = ["0mm", "0mm"]\nradius = "2mm"\n'
            "stiffness_scale = -1\n",
            "must be > 0",
        ),
        ('[[region]]\nshape = "image"\nfile = "none.png"\nstiffness_scale = 2\n', "no such file"),
        ("[[region]\n", "not a valid TOML"),
    ],
    ids=[
        "bare-number",
        "shape",
        "no-tissue",
        "model-mismatch",
        "unknown-key",
        "no-center",
        "negative-scale",
        "image-missing",
        "not-toml",
    ],
)
def test_a_malformed_map_file_is_one_clear_error(tmp_path, body, message):
    with pytest.raises(TissueMapError, match=message) as err:
        map_file.load(_write(tmp_path, body))
    assert str(err.value).startswith(str(tmp_path / "m.toml")) and "\n" not in str(err.value)


def test_a_map_file_reads_every_shape_in_si(tmp_path):
    path = _write(
        tmp_path,
        """
[[region]]
name = "e"
shape = "ellipse"
center = ["1mm", "-2mm"]
semi_axes = ["3mm", "1.5mm"]
angle = "90deg"
depth = "4mm"
thickness = "6mm"
stiffness_scale = 3.5
transition = "0.25mm"
[[region]]
shape = "polygon"
vertices = [["0mm", "0mm"], ["2mm", "0mm"], ["0mm", "2mm"]]
tissue = "beef-liver-nonlinear-rampstep"
""",
    )
    e, p = map_file.load(path).regions
    assert e.center == (1e-3, -2e-3) and e.semi_axes == (3e-3, 1.5e-3)
    assert e.angle == pytest.approx(math.pi / 2) and e.depth == 4e-3 and e.thickness == 6e-3
    assert e.transition == 2.5e-4 and e.healthy_fraction(0.02) == pytest.approx(0.7)
    assert isinstance(p.tissue, NonlinearWiechert) and p.tissue_name.endswith("rampstep")
