"""Leave-one-curve-out validation on synthetic multi-rate ramp-and-hold data."""

from pathlib import Path

import numpy as np
import pytest

from tissuesim import fit
from tissuesim.curves import Curve, read_curve
from tissuesim.errors import ParameterError
from tissuesim.fit.validation import leave_one_out, predict
from tissuesim.rheology import NonlinearWiechert

DATA = Path(__file__).parent / "data" / "synthetic-multirate"
RATES = (3, 30, 300, 3000)  # [mm/min], three decades (tests/data/synthetic-multirate)
NOISE = 5e-4  # [N] the data's noise


def thinned(rate: int, every: int = 10) -> tuple[Curve, np.ndarray]:
    """Every 10th sample, plus the end of the ramp (so the depth history stays exact),
    and the noise-free truth there."""
    path = DATA / f"ramp-hold-{rate}mm-min.csv"
    c = read_curve(path)
    truth = np.loadtxt(path, delimiter=",", skiprows=1)[:, 3]
    end, _ = fit.loading_end(c.x, c.t)
    keep = np.zeros(c.t.size, bool)
    keep[::every] = keep[end] = keep[-1] = True
    return Curve(c.t[keep], c.x[keep], c.f[keep], path.name), truth[keep]


def test_the_true_model_predicts_every_left_out_rate_to_the_noise_level():
    """The data come from the nonlinear Wiechert model (Table 4.4) through the reference
    integrator; fitted to three rates, it predicts the fourth as well as the noise allows."""
    pairs = [thinned(r) for r in RATES]
    curves = [fit.prepare(c, max_dt=0.05) for c, _ in pairs]
    v = leave_one_out("nonlinear-wiechert", curves, starts=3)
    for left, c, (_, truth) in zip(v.left_out, curves, pairs, strict=True):
        noise_fraction = NOISE / c.peak
        # against the noisy data: the noise itself (0.23-0.28 % of peak)
        assert left.rmse_fraction_of_peak < 1.25 * noise_fraction  # achieved 0.97-1.11 x
        assert left.rmse_fraction_of_peak < 0.015  # the goal: 1.5 % of peak
        # against the noise-free truth: below the noise
        f = predict(NonlinearWiechert.from_dict(left.params), c)
        assert np.sqrt(np.mean((f - truth) ** 2)) < NOISE  # achieved 0.11-0.40 x
        assert left.rmse_N == pytest.approx(np.sqrt(np.mean((f - c.f) ** 2)), rel=1e-12)
    assert v.worst_error < 0.0035  # achieved 0.31 %
    ranked = sorted([v], key=lambda r: r.predictive_error)
    assert ranked[0].summary()["model"] == "nonlinear-wiechert"


def test_a_linear_model_predicts_the_other_rates_badly():
    """The linear Wiechert model cannot follow the exponential springs at 3 mm: left-out
    rates miss by several % of peak (BIC alone would not say how much)."""
    curves = [fit.prepare(thinned(r)[0], max_dt=0.05) for r in RATES]
    v = leave_one_out("wiechert", curves, starts=1)
    assert v.predictive_error > 0.03  # achieved 12 % (true model: 0.25 %)
    # every left-out curve has its own fit (to a different subset)
    assert len({tuple(c.params.values()) for c in v.left_out}) == len(RATES)


def test_one_curve_is_refused():
    with pytest.raises(ParameterError, match="at least two"):
        leave_one_out("kelvin", [fit.prepare(thinned(30)[0])])


def test_the_power_law_set_is_the_quadrature_of_its_law():
    """tests/data/synthetic-multirate/power-law: the truth column at 20 samples per file
    against the script's convolution, recomputed; and its law has the limit it must have
    (g_inf = 1: no relaxation, F = sigma_e(x))."""
    import importlib.util

    script = Path(__file__).parent.parent / "scripts" / "make_multirate_data.py"
    spec = importlib.util.spec_from_file_location("make_multirate_data", script)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    for ramp in mod.RAMPS_S:
        data = np.loadtxt(
            DATA / "power-law" / f"ramp-hold-{ramp:g}s.csv", delimiter=",", skiprows=1
        )
        rows = data[:: data.shape[0] // 20]
        f = mod.power_law_force(rows[:, 0], mod.DEPTH_M, ramp, mod.POWER_LAW)
        assert np.max(np.abs(f - rows[:, 3])) < 1e-15  # achieved 0 (the same computation)
    t = np.linspace(0.0, 3.0, 31)
    elastic = {**mod.POWER_LAW, "g_inf": 1.0}
    f = mod.power_law_force(t, 3e-3, 1.0, elastic)
    exact = elastic["A"] * np.expm1(elastic["B"] * np.minimum(t, 1.0) * 3e-3)
    assert np.max(np.abs(f - exact)) < 1e-12  # achieved 2.8e-17
