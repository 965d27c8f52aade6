"""The depth of a buried inclusion from force curves (tissuesim.active.depth).

References: the simulator's own presses (its grid, contact and element stepping) on
shipped phantoms whose depth is known; the estimator sees only the curves, the outline
and the healthy tissue's law.
"""

import math

import numpy as np
import pytest

from tissuesim.active import depth as D
from tissuesim.active.bench import run_one
from tissuesim.active.phantoms import phantoms
from tissuesim.active.press import Presser, PressSetup
from tissuesim.errors import ProtocolError
from tissuesim.scan import IDEAL_SENSOR, ForceSensorModel

PH = {p.name: p for p in phantoms()}
SETUP = PressSetup()
COLUMN = SETUP.scene().grid.thickness


def _inclusion(name):
    inc = PH[name].map.inclusions((20e-3, 20e-3))[0]
    return np.asarray(inc["centre_m"]), inc["region"]


def _curves(name, sensor, seed=0):
    c, region = _inclusion(name)
    presser = Presser(PH[name].map, PressSetup(sensor=sensor), np.random.default_rng(seed))
    return [(c, *D.curve_samples(presser.press(*c, depth=d).curve)) for d in D.PRESS_DEPTHS]


def _estimate(name, curves, setup=SETUP):
    _, region = _inclusion(name)
    base = PH[name].map.base
    return D.estimate_depth(curves, region, base, setup, D.healthy_secant(base, setup), COLUMN)


def test_the_force_curve_model_matches_the_simulators_press():
    # the forward model of every sample of a press's ramp and hold, at the true (z, r),
    # against the press itself (ideal sensor): achieved 0.25-0.5 % at the hold
    name = "single-d6-r8.2-z3"
    c, region = _inclusion(name)
    base = PH[name].map.base
    iz = int(np.argmin(abs(D.DEPTHS - region.depth)))
    assert D.DEPTHS[iz] == pytest.approx(region.depth)
    for at, t, x, f in _curves(name, IDEAL_SENSOR):
        s, a, b = D.collapse(region, at, float(x.max()), SETUP.sphere)
        # the hypothesis nearest the truth in ratio: rebuild the exact one instead
        from tissuesim.rheology.base import Network
        from tissuesim.tissue import mixing

        h = mixing.arrays(base.network())
        i = mixing.arrays(base.scaled(region.stiffness_scale).network())
        net = Network(**mixing.series(h, i, region.healthy_fraction(COLUMN)))
        model = D.element_forces(net, t, x, s)[:, 0, :] @ a
        model = model + D.element_forces(base.network(), t, x, s)[:, 0, :] @ b
        held = x >= x.max() - 1e-9
        assert np.max(np.abs(model[held] / f[held] - 1)) < 0.01  # achieved 0.005
        deep = x > 0.5 * x.max()
        assert np.max(np.abs(model[deep] - f[deep])) < 0.01 * f.max()  # achieved 0.004


@pytest.mark.parametrize(("name", "depth"), [("single-d6-r8.2-z3", 3e-3), ("single-d4-r8.2", 0.0)])
def test_a_quiet_sensor_recovers_the_depth(name, depth):
    # 10 uN of noise: the curves' shape then pins the depth to the grid of hypotheses
    quiet = ForceSensorModel(noise=1e-5)
    e = _estimate(name, _curves(name, quiet), PressSetup(sensor=quiet))
    assert e.mode == pytest.approx(depth, abs=1e-9)
    assert abs(e.mean - depth) < 0.1e-3  # achieved < 0.01 mm
    assert e.sd < 0.1e-3


def test_an_ideal_sensor_gives_a_finite_estimate():
    # no sensor noise: only the model's ripple weighs the samples (floored at 1 % of the
    # peak force), so the untouched samples' zero force divides nothing by zero
    name = "single-d6-r8.2-z3"
    e = _estimate(name, _curves(name, IDEAL_SENSOR), PressSetup(sensor=IDEAL_SENSOR))
    assert np.all(np.isfinite(e.p)) and math.isclose(e.p.sum(), 1.0)
    # the grid's ripple is then the only error, and it is not white: achieved 3.23 mm,
    # sd 0.07 mm, 95 % interval 2.82-3.24 mm
    assert abs(e.mean - 3e-3) < 0.3e-3 and e.low <= 3e-3 <= e.high


def test_the_uncertainty_is_calibrated_on_a_buried_inclusion():
    # the thesis's sensor, drawn again over one ideal press pair: the posterior's sd must
    # match the scatter of its mean (achieved: rms z 0.93, 15 of 16 truths inside the
    # 95 % interval, over these 16 draws)
    name = "single-d6-r8.2-z3"
    ideal = _curves(name, IDEAL_SENSOR)
    rng = np.random.default_rng(5)
    z, inside = [], 0
    for _ in range(16):
        curves = [(c, t, x, SETUP.sensor.measure(f, rng)) for c, t, x, f in ideal]
        e = _estimate(name, curves)
        z.append((e.mean - 3e-3) / e.sd)
        inside += e.low <= 3e-3 <= e.high
    assert 0.6 < math.sqrt(np.mean(np.square(z))) < 1.4
    assert inside >= 13
    assert 0.5e-3 < e.sd < 3e-3  # the thesis's sensor: about 1.3 mm (docs)


def test_a_run_presses_the_outlined_inclusion_and_scores_its_depth():
    out = run_one("gp-uncertainty", PH["single-d6-r8.2-z3"], 0, budget=14)
    assert out["presses"] == 14 and out["depth_presses"] == len(D.PRESS_DEPTHS)
    assert out["found"] and out["estimated_inclusions"] == 1
    assert out["depth_error_m"] == pytest.approx(out["depth_m"] - 3e-3)
    assert abs(out["depth_error_m"]) < 3 * out["depth_sd_m"]
    assert out["depth_z"] == pytest.approx(out["depth_error_m"] / out["depth_sd_m"])


def test_nothing_outlined_presses_no_depth():
    out = run_one("gp-uncertainty", PH["uniform"], 0, budget=9)
    assert not out["found"]
    assert out["depth_presses"] == 0 and out["depth_m"] is None and out["depth_error_m"] is None


def test_a_press_below_the_sensors_resolution_reads_zero_not_an_error():
    # 1 mm into the healthy liver is about 0.1 mN, below a 2.5 mN step: without noise the
    # press reads 0 N throughout (it failed in the scan's footprint moment, which needs a
    # force; a noisy 2 mm depth press on a soft inclusion met it in the benchmark)
    steps = PressSetup(sensor=ForceSensorModel(resolution=2.5e-3))
    p = Presser(PH["uniform"].map, steps, np.random.default_rng(0)).press(0.0, 0.0, depth=1e-3)
    assert p.stiffness == 0.0 and p.curve.f.max() == 0.0


def test_a_depth_estimate_needs_a_press():
    _, region = _inclusion("single-d4-r8.2")
    with pytest.raises(ProtocolError, match="at least one press that read a force"):
        D.estimate_depth([], region, PH["uniform"].map.base, SETUP, 1.7, COLUMN)
