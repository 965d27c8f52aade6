"""The press's forward model (its footprint on the tissue's own element law) and the
inclusions fitted through it: the physics against the simulator's presses, the fit on
presses the model itself makes (no simulation)."""

import math

import numpy as np
import pytest

from tissuesim.active import Presser, PressSetup, estimate, phantoms
from tissuesim.active.fit import fit, predict
from tissuesim.active.footprint import Footprint
from tissuesim.active.press import Press
from tissuesim.scan.sensor import ForceSensorModel
from tissuesim.tissue.maps import TissueMap
from tissuesim.tissue.regions import Disc, Ellipse

HALF = 6e-3
BASE = phantoms("uniform")[0].map.base
FP = Footprint.of(BASE, PressSetup())
PLANE = np.array([math.log(1.6), 0.0, 0.0])
"""The background: 1.6 N/m, the liver under the fast press, flat."""


def test_the_half_maximum_is_not_the_boundary_of_a_disc():
    """The 3 mm sphere pressed 3 mm: rms footprint 1.09 mm; at the edge of a 2 mm disc a
    press reads 0.78 of the centre's contrast, at the edge of a 6 mm one 0.42, of a 40 mm
    one nearly 1/2 (achieved 0.778, 0.424, 0.487)."""
    assert math.sqrt(FP.second_moment()) == pytest.approx(1.09e-3, abs=0.01e-3)
    assert FP.weights.sum() == pytest.approx(1.0)
    assert FP.edge_fraction(1e-3) == pytest.approx(0.778, abs=0.005)
    assert FP.edge_fraction(3e-3) == pytest.approx(0.424, abs=0.005)
    assert 0.48 < FP.edge_fraction(20e-3) < 0.5


def test_the_footprint_predicts_the_simulated_press():
    """Ideal sensor, 32 x 32 nodes: a press on a disc 3x stiffer (radius 2 mm) reads the
    model's contrast at its centre and 2 mm out within 1.5 % of the excess (achieved 0.35
    and 0.64 %), and on a straight edge half of it (achieved 0.500)."""
    setup = PressSetup(sensor=ForceSensorModel(), hold=0.05)
    fp = Footprint.of(BASE, setup)
    rng = np.random.default_rng(0)
    s0 = Presser(TissueMap(BASE), setup, rng).press(0.0, 0.0).stiffness
    disc = Disc(stiffness_scale=3.0, radius=2e-3, center=(0.3e-3, 0.0))
    on = Presser(TissueMap(BASE, (disc,)), setup, rng)
    for x in (0.3e-3, 2.3e-3):
        measured = on.press(x, 0.0).stiffness / s0 - 1
        model = fp.contrast(np.array([[x, 0.0]]), lambda q: 2.0 * disc.weight(q, None))[0]
        assert measured == pytest.approx(model, abs=0.015 * 2.0), x
    half = Disc(stiffness_scale=3.0, radius=0.1, center=(-0.1, 0.0))
    edge = Presser(TissueMap(BASE, (half,)), setup, rng).press(0.0, 0.0).stiffness / s0 - 1
    assert edge / 2.0 == pytest.approx(0.5, abs=0.01)


def model_presses(shape, n, rng, noise=0.03):
    """``n`` presses uniform over the scan area on ``shape`` (over 1.6 N/m), read by the
    forward model with ``noise`` multiplicative noise."""
    xy = rng.uniform(-HALF, HALF, (n, 2))
    lnS = predict([shape], PLANE, FP, xy)
    S = np.exp(lnS) * (1 + noise * rng.standard_normal(n))
    return [Press(x, y, s, noise * s, 0.2) for (x, y), s in zip(xy, S, strict=True)]


def test_the_fit_recovers_a_disc_the_map_shrinks():
    """30 random presses on a 6 mm disc 4.5x stiffer, 3 % noise: the fitted outline has
    IoU above 0.85 with the disc (achieved 0.91), the half-maximum map's below 0.7
    (achieved 0.59, its area 41 % too small); centre within 0.2 mm (achieved 0.07)."""
    disc = Ellipse(stiffness_scale=4.5, center=(-1.0e-3, 1.5e-3), semi_axes=(3e-3, 3e-3))
    rng = np.random.default_rng(4)
    presses = model_presses(disc, 30, rng)
    truth = None
    iou = {}
    for name, fp in (("fit", FP), ("map", None)):
        est = estimate(presses, HALF, np.random.default_rng(1), footprint=fp)
        truth = disc.weight(est.xy, None) >= 0.5
        iou[name] = (truth & est.mask).sum() / (truth | est.mask).sum()
        if fp is not None:
            assert math.dist(est.components[0]["centre_m"], disc.center) < 0.2e-3
    assert iou["fit"] > 0.85 and iou["map"] < 0.7, iou


def test_the_fit_prefers_an_ellipse_only_when_the_presses_show_one():
    """Presses on a 2:1 ellipse (semi-axes 4 and 2 mm, 30 deg) give an ellipse of about
    that aspect (achieved 2.04); on a disc (radius 3 mm), a disc (achieved 2.97 mm) (BIC)."""
    rng = np.random.default_rng(2)
    ell = Ellipse(stiffness_scale=5.0, center=(0.5e-3, 0.0), semi_axes=(4e-3, 2e-3), angle=0.5)
    f = fit(model_presses(ell, 40, rng), FP, [((0.0, 0.0), 3e-3, 3.0)], PLANE, 0.03)
    a, b = f.shapes[0].semi_axes
    assert max(a, b) / min(a, b) == pytest.approx(2.0, rel=0.15)
    disc = Ellipse(stiffness_scale=5.0, center=(0.5e-3, 0.0), semi_axes=(3e-3, 3e-3))
    f = fit(model_presses(disc, 40, rng), FP, [((0.0, 0.0), 2e-3, 3.0)], PLANE, 0.03)
    a, b = f.shapes[0].semi_axes
    assert a == b and a == pytest.approx(3e-3, rel=0.05)


def test_the_level_set_seeks_the_level_the_fitted_outline_sits_at():
    """With the footprint, gp-levelset's level is the presses' excess on the fitted
    outline: below the half maximum for a 6 mm disc (edge fraction 0.42), above it for a
    2 mm one (0.78) (achieved, in ln S: 0.87 and 1.29 times the half-maximum level)."""
    from tissuesim.active import make_strategy
    from tissuesim.active.estimate import level

    ratio = {}
    for radius in (3e-3, 1e-3):
        disc = Ellipse(stiffness_scale=6.0, center=(0.5e-3, 0.5e-3), semi_axes=(radius, radius))
        rng = np.random.default_rng(3)
        strat = make_strategy("gp-levelset", HALF, rng, 14, FP)
        presses = []
        while (pt := strat.next_press(presses)) is not None:
            lnS = predict([disc], PLANE, FP, np.array([pt]))[0]
            S = math.exp(lnS) * (1 + 0.01 * rng.standard_normal())
            presses.append(Press(pt[0], pt[1], S, 0.01 * S, 0.2))
        mu, _ = strat.last_map.predict(strat.candidates)
        ratio[radius] = strat.h / level(mu)
    assert ratio[3e-3] < 0.95 and ratio[1e-3] > 1.15, ratio


def test_one_inclusion_the_map_splits_in_two_is_fitted_as_one():
    """Starts of two discs 3 mm apart on presses of one 4 mm disc: BIC keeps one (a second
    disc buys chi^2 4.5 of the 4 ln 30 = 13.6 it must; achieved: one, at 0.05 mm)."""
    disc = Ellipse(stiffness_scale=8.0, center=(0.0, 1e-3), semi_axes=(2e-3, 2e-3))
    presses = model_presses(disc, 30, np.random.default_rng(6))
    starts = [((-1.5e-3, 1e-3), 1e-3, 2.0), ((1.5e-3, 1e-3), 1e-3, 2.0)]
    f = fit(presses, FP, starts, PLANE, 0.03)
    assert len(f.shapes) == 1 and math.dist(f.shapes[0].center, disc.center) < 0.2e-3
