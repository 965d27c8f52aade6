"""The margin region of a map estimate: the points a fitted inclusion may reach with
probability at least MARGIN_PROBABILITY, from the fit's parameter covariance (inflated by
the reduced chi^2). On presses the forward model itself makes (no simulation)."""

import math

import numpy as np
import pytest
from scipy.stats import norm
from test_active_fit import FP, HALF, PLANE, model_presses

from tissuesim.active import estimate, phantoms
from tissuesim.active.estimate import MARGIN_PROBABILITY, eval_grid, inside, inside_probability
from tissuesim.active.fit import covariance, fit
from tissuesim.active.score import score
from tissuesim.tissue.regions import Ellipse

CENTRE, RADIUS = (0.5e-3, -0.5e-3), 2.5e-3
DISC = Ellipse(stiffness_scale=4.0, center=CENTRE, semi_axes=(RADIUS, RADIUS))
"""A 5 mm disc 4x stiffer."""


def edge(n=32):
    """[m] ``n`` points on the true outline of :data:`DISC`."""
    t = np.linspace(0.0, 2 * math.pi, n, endpoint=False)
    return np.column_stack([CENTRE[0] + RADIUS * np.cos(t), CENTRE[1] + RADIUS * np.sin(t)])


def disc_fit(presses, sd):
    """The fit of one inclusion to ``presses`` over ``DISC`` (``sd``: their stated noise
    of ln S), from one start near it."""
    return fit(presses, FP, [((0.0, 0.0), 2e-3, 2.0)], PLANE, sd, radius_starts=(1.0,))


def test_the_margin_region_contains_the_best_estimate():
    """30 presses on a 6 mm disc 4.5x stiffer, 3 % noise (an ellipse by BIC): every point
    of the fitted outline has P(inside) of at least MARGIN_PROBABILITY on its own (achieved
    at least 0.49), the margin region holds it and the disc (achieved 124 points against the
    outline's 110, the disc's 112), and P is 1 at the centre and 0 far away. Without the
    footprint there is no fit and the margin region is the map's mask; its scores are the
    best estimate's."""
    disc = Ellipse(stiffness_scale=4.5, center=(-1.0e-3, 1.5e-3), semi_axes=(3e-3, 3e-3))
    presses = model_presses(disc, 30, np.random.default_rng(4))
    est = estimate(presses, HALF, np.random.default_rng(1), footprint=FP)
    p = est.p_inside
    assert p.shape == est.mask.shape and p.min() >= 0.0 and p.max() <= 1.0
    assert p[est.mask].min() >= MARGIN_PROBABILITY
    assert np.all(est.margin[est.mask]) and est.margin.sum() > est.mask.sum()
    truth = disc.weight(est.xy, None) >= 0.5
    assert np.all(est.margin[truth])
    far = np.hypot(est.xy[:, 0] - disc.center[0], est.xy[:, 1] - disc.center[1])
    assert np.all(p[far < 1.5e-3] == 1.0) and np.all(p[far > 5e-3] == 0.0)
    # the same draws every time: a rescore reproduces the margin
    assert np.array_equal(inside_probability(est.fitted, est.xy), p)
    plain = estimate(presses, HALF, np.random.default_rng(1))
    assert plain.p_inside is None and plain.margin is plain.mask
    s = score(plain, phantoms("single-d6-r4.5")[0])
    assert (s["margin_sensitivity"], s["margin_specificity"], s["margin_iou"]) == (
        s["sensitivity"],
        s["specificity"],
        s["iou"],
    )
    assert s["margin_area_m2"] == s["estimated_area_m2"]


def test_the_margin_region_is_scored_as_a_region():
    """A phantom's 4 mm disc 8.2x stiffer, 30 model presses: the margin region is at least
    as sensitive and at most as specific as the best estimate, and holds all of the
    inclusion (achieved: sensitivity 0.88 and 1, specificity 1 and 0.997, IoU 0.88 and
    0.96)."""
    ph = phantoms("single-d4-r8.2")[0]
    presses = model_presses(ph.truth_regions()[0], 30, np.random.default_rng(8))
    s = score(estimate(presses, HALF, np.random.default_rng(1), footprint=FP), ph)
    assert s["margin_sensitivity"] >= s["sensitivity"] and s["margin_clear"] is True
    assert s["margin_specificity"] <= s["specificity"] and s["margin_specificity"] > 0.95
    assert s["margin_area_m2"] > s["estimated_area_m2"]
    assert 0 < s["margin_iou"] <= 1


def test_a_true_boundary_point_is_left_out_of_the_margin_as_often_as_promised():
    """Calibration: 30 noise realisations of 30 random presses on a disc with 3 % noise,
    each fitted; on the true outline P(inside) should be uniform over realisations, so that
    a boundary point is left out (P < MARGIN_PROBABILITY) in 5 % of them. The fraction left
    out (achieved 0.064; realisations cluster, one radius error moves a whole outline, so
    its standard error over 30 is about 0.03) and the rms of the normal score of P
    (achieved 1.15, its mean -0.10; 1 and 0 when calibrated)."""
    u = []
    for i in range(30):
        presses = model_presses(DISC, 30, np.random.default_rng(100 + i), 0.03)
        u.append(inside_probability(disc_fit(presses, 0.03), edge()))
    u = np.array(u)
    left_out = float(np.mean(u < MARGIN_PROBABILITY))
    assert 0.01 <= left_out <= 0.12, left_out
    z = norm.ppf(np.clip(u, 5e-4, 1 - 5e-4))  # the draws resolve 1/1000
    assert 0.75 <= math.sqrt(float(np.mean(z**2))) <= 1.35
    assert abs(float(np.mean(z))) < 0.5  # no bias inwards or outwards


def test_a_reduced_chi2_above_one_widens_the_margin():
    """The covariance is (J^T J)^-1 times the reduced chi^2 where above 1, never narrowed.
    Presses with 6 % noise fitted as if it were 2 % (reduced chi^2 6.5-9.8): the margin
    beyond the best estimate is about as wide as with the noise stated right (achieved 58
    against 52 points over three realisations; without the inflation 23)."""
    jac = np.random.default_rng(0).standard_normal((30, 4))
    bare = np.linalg.inv(jac.T @ jac)
    for chi2, scale in ((4 * 26, 4.0), (0.5 * 26, 1.0)):
        cov, red = covariance(jac, chi2)
        assert red == pytest.approx(chi2 / 26) and cov == pytest.approx(bare * scale)
    xy, _ = eval_grid(HALF)
    width = {}
    for stated in (0.06, 0.02):
        width[stated] = 0
        for seed in range(3):
            f = disc_fit(model_presses(DISC, 30, np.random.default_rng(seed), 0.06), stated)
            if stated == 0.02:
                assert f.reduced_chi2 > 4
            best = inside(f.shapes, xy)
            margin = best | (inside_probability(f, xy) >= MARGIN_PROBABILITY)
            width[stated] += int(margin.sum() - best.sum())
    assert width[0.02] >= 0.8 * width[0.06], width
    # a misspecified shape: an irregular 9-gon fitted as an ellipse, 1 % noise
    poly = phantoms("single-irregular-d6-r4.5")[0].truth_regions()[0]
    presses = model_presses(poly, 30, np.random.default_rng(1), 0.01)
    f = fit(presses, FP, [(poly.geometry(None)[0], 3e-3, 3.0)], PLANE, 0.01, (1.0,))
    assert f.reduced_chi2 > 2  # the model's misfit seen: the inflation applies
