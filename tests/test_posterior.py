"""The posterior sampler: a closed form, coverage, and the measured Ecoflex ramp."""

from pathlib import Path

import numpy as np
import pytest

from tissuesim import fit, protocols
from tissuesim.curves import read_curve
from tissuesim.fit import posterior
from tissuesim.fit.objective import Objective
from tissuesim.rheology import Kelvin, KelvinVoigt
from tissuesim.synthetic import sampled_curve

ECOFLEX = Path(__file__).parent / "data" / "ecoflex-compression-ramp" / "EF30_0T_A1.csv"


def sample(curves, model, starts=1, **kw):
    r = fit.fit(model, curves, starts=starts)
    obj = Objective(fit.make_space(fit.model_class(model), curves), curves)
    kw.setdefault("spread", posterior.start_spread(r.rel_std_errors))
    return r, posterior.sample(obj, r.theta, **kw)


def test_kelvin_voigt_posterior_is_the_closed_form():
    """F = k x + b v is linear in (k, b): with flat priors and the noise integrated out
    (Jeffreys), the posterior is Student-t, mean the least-squares solution, covariance
    s^2 (A^T A)^-1 nu / (nu - 2), nu = N - 2 (Gaussian for large N)."""
    truth = KelvinVoigt(k=200.0, b=50.0)
    rng = np.random.default_rng(3)
    c = fit.prepare(sampled_curve(truth, protocols.cycles(4e-3, 5e-3, 2, 1e-3), 100.0, 2e-3, rng))
    _, post = sample([c], "kelvin-voigt", prior="uniform", walkers=16, steps=1500, seed=1)
    v = np.diff(c.x_sim, prepend=0.0) / np.diff(c.t_sim, prepend=-1.0)  # the engine's rate
    a = np.column_stack([c.x_sim, v])[c.at]
    coef, ssr, *_ = np.linalg.lstsq(a, c.f, rcond=None)
    nu = c.samples - 2
    sd = np.sqrt(np.diag(ssr[0] / nu * np.linalg.inv(a.T @ a) * nu / (nu - 2)))
    mean, got_sd = post.values.mean(axis=0), post.values.std(axis=0)
    assert np.all(np.abs(mean - coef) < 0.1 * sd)  # achieved 0.08 sd (k), 0.03 sd (b)
    assert got_sd == pytest.approx(sd, rel=0.1)  # achieved 0.5 %, 0.2 %
    ci = post.intervals()
    assert ci["k"][0] < truth.k < ci["k"][1] and ci["b"][0] < truth.b < ci["b"][1]
    assert post.noise[0]["mean_N"] == pytest.approx(2e-3, rel=0.1)  # achieved 2.02 mN
    assert post.ess.min() > 500  # achieved 705


def test_standard_linear_solid_intervals_cover_the_truth_at_their_level():
    """Kelvin (SLS) is nonlinear in its parameters: 95 % intervals over 6 seeded data sets
    x 3 parameters should miss about once (binomial: P(more than 3 misses) = 1.1 %)."""
    truth = Kelvin(k0=80.0, k1=110.0, b1=36.0)
    h = protocols.ramp_hold(4e-3, 750e-3 / 60, 10.0, 1e-3)
    misses = 0
    for seed in range(6):
        rng = np.random.default_rng(100 + seed)
        c = fit.prepare(sampled_curve(truth, h, 20.0, 5e-3, rng))
        _, post = sample([c], "kelvin", walkers=12, steps=300, seed=seed)
        ci = post.intervals()
        misses += sum(not ci[n][0] < v < ci[n][1] for n, v in truth.as_dict().items())
    assert misses <= 3  # achieved 1 of 18


def test_ecoflex_posterior_flags_what_gauss_newton_flags():
    """The 8-parameter nonlinear Wiechert on the measured Ecoflex ramp (CC BY 4.0): the
    posterior (short chain, 10 ms steps: a test, not a converged run) leaves b1 as
    undetermined as the Gauss-Newton analysis does, and nothing else."""
    c = [fit.prepare(read_curve(ECOFLEX), max_dt=0.1)]
    r, post = sample(c, "nonlinear-wiechert", starts=4, walkers=32, steps=400, seed=0)
    assert r.undetermined == ["b1"]
    assert post.undetermined == r.undetermined
    s = post.summary()
    assert set(s["credible_95"]) == set(r.model.as_dict()) and not s["converged"]
