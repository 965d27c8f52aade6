"""The parameters' posterior, sampled by an ensemble MCMC (emcee's affine-invariant
stretch move: Goodman & Weare, Comm. App. Math. Comp. Sci. 5, 2010; Foreman-Mackey et
al., PASP 125, 2013).

Model (docs/fitting.md):

- parameters ``theta = ln p`` within the fit's bounds (:mod:`tissuesim.fit.space`);
- prior ``log-uniform`` (flat in ``theta``: every decade of a parameter equally
  likely, the default) or ``uniform`` (flat in ``p`` itself: density ``e^theta``
  in ``theta``); zero outside the bounds and for sets a model rule forbids;
- likelihood: the weighted residuals of curve ``c`` (:mod:`tissuesim.fit.objective`)
  independent Gaussian with an unknown standard deviation ``sigma_c`` of their own
  (the noise level, one per curve), under Jeffreys' prior ``1 / sigma_c``;
  ``sigma_c`` is integrated out in closed form,
  ``p(theta | data) ~ prior(theta) prod_c SSR_c(theta)^(-N_c / 2)``,
  and sampled afterwards from its conditional, ``sigma_c^2 | theta ~
  InvGamma(N_c / 2, SSR_c / 2)``.

Every step evaluates all walkers in one batched simulation (``vectorize=True``).
Convergence: the integrated autocorrelation time ``tau`` of every parameter
(emcee's estimator), the effective sample size ``samples / tau``, and the
rule of thumb that the kept chain be longer than 50 ``tau``.
"""

import math
import time
from dataclasses import dataclass, field

import numpy as np

from tissuesim.errors import ParameterError
from tissuesim.fit.objective import Objective
from tissuesim.fit.uncertainty import UNDETERMINED_REL_SE

PRIORS = ("log-uniform", "uniform")

CONVERGED_TAUS = 50
"""Kept chain length, in autocorrelation times, taken as converged (emcee's advice)."""

BOUND_MARGIN = 0.05
"""Distance [in ln p] of a 95 % interval's end to a bound that counts as touching it."""


@dataclass
class Posterior:
    """Samples of the posterior and their summary.

    Attributes:
        names: parameter names; ``samples`` ``(S, p)`` the kept samples of ``theta = ln p``.
        log_prob: their log-posterior (up to a constant), ``(S,)``.
        tau: autocorrelation time of each parameter [steps]; ``ess`` the effective
            sample size (kept samples over ``tau``).
        noise: per curve, the noise level's posterior mean and 95 % interval, in the
            weighted units of the residuals, and [N] for the ``peak`` weighting.
    """

    names: tuple[str, ...]
    samples: np.ndarray = field(repr=False)
    log_prob: np.ndarray = field(repr=False)
    prior: str
    walkers: int
    steps: int
    burn: int
    acceptance: float
    tau: np.ndarray
    ess: np.ndarray
    converged: bool
    noise: list[dict]
    lower: np.ndarray = field(repr=False)
    upper: np.ndarray = field(repr=False)
    wall_time_s: float = 0.0
    evaluations: int = 0

    @property
    def values(self) -> np.ndarray:
        """Samples of the parameters themselves (SI), ``(S, p)``."""
        return np.exp(self.samples)

    def intervals(self, level: float = 0.95) -> dict[str, tuple[float, float]]:
        """Central credible interval of every parameter (SI)."""
        q = 50 * (1 - level), 50 * (1 + level)
        lo, hi = np.percentile(self.values, q, axis=0)
        return {n: (float(a), float(b)) for n, a, b in zip(self.names, lo, hi, strict=True)}

    @property
    def undetermined(self) -> list[str]:
        """Parameters the data do not pin down: posterior standard deviation of ``ln p``
        above :data:`UNDETERMINED_REL_SE` (the Gauss-Newton threshold on the relative
        standard error), or a 95 % interval reaching a bound (the prior decides)."""
        sd = self.samples.std(axis=0)
        lo, hi = np.percentile(self.samples, (2.5, 97.5), axis=0)
        touch = (lo - self.lower < BOUND_MARGIN) | (self.upper - hi < BOUND_MARGIN)
        return [
            n
            for n, s, t in zip(self.names, sd, touch, strict=True)
            if t or not s <= UNDETERMINED_REL_SE
        ]

    def summary(self) -> dict:
        v = self.values
        ci = self.intervals()
        return {
            "sampler": "emcee (affine-invariant ensemble, stretch move)",
            "prior": self.prior,
            "likelihood": "Gaussian residuals per curve, noise level integrated out "
            "(Jeffreys prior)",
            "walkers": self.walkers,
            "steps": self.steps,
            "burn": self.burn,
            "kept_samples": int(self.samples.shape[0]),
            "acceptance_fraction": self.acceptance,
            "autocorrelation_time_steps": dict(zip(self.names, self.tau.tolist(), strict=True)),
            "effective_sample_size": dict(zip(self.names, self.ess.tolist(), strict=True)),
            "converged": self.converged,
            "mean": dict(zip(self.names, v.mean(axis=0).tolist(), strict=True)),
            "median": dict(zip(self.names, np.median(v, axis=0).tolist(), strict=True)),
            "sd": dict(zip(self.names, v.std(axis=0).tolist(), strict=True)),
            "sd_log": dict(zip(self.names, self.samples.std(axis=0).tolist(), strict=True)),
            "credible_95": {n: list(ci[n]) for n in self.names},
            "undetermined": self.undetermined,
            "noise": self.noise,
            "wall_time_s": self.wall_time_s,
            "evaluations": self.evaluations,
            "samples_per_s": self.evaluations / self.wall_time_s if self.wall_time_s else None,
        }


def sample(
    obj: Objective,
    theta0: np.ndarray,
    prior: str = "log-uniform",
    walkers: int | None = None,
    steps: int = 2000,
    burn: int | None = None,
    seed: int = 0,
    spread: float | np.ndarray = 1e-3,
) -> Posterior:
    """Sample the posterior of ``obj``'s parameters, walkers started in a small ball
    (``spread`` [in ln p], one for all or one per parameter) around ``theta0`` (normally
    the least-squares optimum: :func:`start_spread` from its standard errors).

    Args:
        walkers: ensemble size (default: the larger of 4 p and 16, even).
        steps: steps of every walker; ``burn``: first steps dropped (default a quarter).

    Raises:
        ParameterError: unknown prior, or too few walkers or steps.
    """
    import emcee  # imported when used

    if prior not in PRIORS:
        raise ParameterError("prior", f"must be one of {', '.join(PRIORS)}, got {prior!r}")
    space = obj.space
    p = space.size
    walkers = walkers or max(16, 4 * p)
    walkers += walkers % 2
    if walkers < 2 * p:
        raise ParameterError("walkers", f"needs at least 2 x {p} parameters, got {walkers}")
    burn = steps // 4 if burn is None else burn
    if not 0 <= burn < steps:
        raise ParameterError("steps", f"must exceed the burn-in {burn}, got {steps}")
    counts = [c.samples for c in obj.curves]

    def ssr(thetas: np.ndarray) -> np.ndarray:
        """Sum of squared weighted residuals of every curve ``(P, curves)`` (inf: invalid)."""
        parts = [np.sum(obj.weigh(j, f) ** 2, axis=0) for j, f in enumerate(obj.forces(thetas))]
        out = np.stack(parts, axis=1)
        return np.where(np.isfinite(out), out, np.inf)

    def log_prob(thetas: np.ndarray) -> np.ndarray:
        thetas = np.atleast_2d(thetas)
        inside = np.all((thetas >= space.lower) & (thetas <= space.upper), axis=1)
        lp = np.full(thetas.shape[0], -np.inf)
        if np.any(inside):
            s = ssr(thetas[inside])
            ll = -0.5 * np.sum(np.asarray(counts) * np.log(s), axis=1)
            if prior == "uniform":
                ll = ll + np.sum(thetas[inside], axis=1)
            lp[inside] = np.where(np.isfinite(ll), ll, -np.inf)
        return lp

    rng = np.random.default_rng(seed)
    start = theta0 + spread * rng.standard_normal((walkers, p))
    start = np.clip(start, space.lower + 1e-9, space.upper - 1e-9)
    t0 = time.perf_counter()
    evaluations0 = obj.evaluations
    sampler = emcee.EnsembleSampler(walkers, p, log_prob, vectorize=True)
    sampler.random_state = np.random.RandomState(int(rng.integers(2**31))).get_state()
    sampler.run_mcmc(start, steps, progress=False)
    wall = time.perf_counter() - t0
    chain = sampler.get_chain(discard=burn, flat=True)
    lp = sampler.get_log_prob(discard=burn, flat=True)
    tau = np.asarray(sampler.get_autocorr_time(discard=burn, tol=0), dtype=float)
    kept = steps - burn
    ess = kept * walkers / np.maximum(tau, 1.0)
    converged = bool(np.all(np.isfinite(tau)) and kept > CONVERGED_TAUS * np.max(tau))
    noise = _noise(obj, chain, ssr, counts, rng)
    return Posterior(
        names=space.names,
        samples=chain,
        log_prob=lp,
        prior=prior,
        walkers=walkers,
        steps=steps,
        burn=burn,
        acceptance=float(np.mean(sampler.acceptance_fraction)),
        tau=tau,
        ess=ess,
        converged=converged,
        noise=noise,
        lower=space.lower,
        upper=space.upper,
        wall_time_s=wall,
        evaluations=obj.evaluations - evaluations0,
    )


def start_spread(rel_std_errors: dict[str, float]) -> np.ndarray:
    """A starting ball inside the posterior: a tenth of each Gauss-Newton standard error
    of ``ln p``, kept within [1e-5, 0.05] (a flat direction has an infinite one)."""
    se = np.array(list(rel_std_errors.values()), dtype=float)
    return np.clip(0.1 * np.where(np.isfinite(se), se, 0.5), 1e-5, 0.05)


def _noise(obj: Objective, chain, ssr, counts, rng, draws: int = 400) -> list[dict]:
    """Each curve's noise level: sigma_c drawn from its conditional given every one of
    ``draws`` posterior samples (inverse gamma), summarised."""
    pick = chain[rng.choice(chain.shape[0], size=min(draws, chain.shape[0]), replace=False)]
    s = ssr(pick)
    out = []
    for j, (c, n) in enumerate(zip(obj.curves, counts, strict=True)):
        sigma = np.sqrt(s[:, j] / (2.0 * rng.gamma(n / 2.0, 1.0, size=s.shape[0])))
        entry = {
            "curve": c.name,
            "weighted_mean": float(sigma.mean()),
            "weighted_95": [float(v) for v in np.percentile(sigma, (2.5, 97.5))],
        }
        if obj.weighting == "peak":  # weighted residual = error / (peak sqrt N)
            scale = c.peak * math.sqrt(n)
            entry["mean_N"] = float(sigma.mean() * scale)
            entry["interval_95_N"] = [float(v * scale) for v in entry["weighted_95"]]
        out.append(entry)
    return out
