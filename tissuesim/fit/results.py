"""What a fit reports: per-curve errors, information criteria, uncertainty, cost."""

import math
from dataclasses import dataclass, field

import numpy as np

from tissuesim.fit import pinning
from tissuesim.fit.curves import small_strain_modulus
from tissuesim.fit.objective import Objective, batch_forces
from tissuesim.fit.uncertainty import gauss_newton, undetermined
from tissuesim.rheology import ModelParams


@dataclass
class CurveFit:
    """One curve's errors under a fit.

    Attributes:
        rmse_N: root-mean-square error [N]; ``rmse_fraction_of_peak`` the same over the
            curve's peak force.
        small_strain_modulus_N_per_m: the data's tangent stiffness [N/m] over 0.5-5 %
            strain (least-squares slope of force against depth on the loading; None
            without the specimen's height).
        small_strain_modulus_error: the model's slope over the same samples, relative
            to the data's (model / data - 1).
    """

    name: str
    samples: int
    peak_force_N: float
    rmse_N: float
    rmse_fraction_of_peak: float
    max_error_fraction_of_peak: float
    ideal_step: bool
    small_strain_modulus_N_per_m: float | None = None
    small_strain_modulus_error: float | None = None


@dataclass
class FitResult:
    """A fitted model with its quality, uncertainty and cost of fitting."""

    model: ModelParams
    optimizer: str
    cost: str
    curves: list[CurveFit]
    rmse_sum_N: float
    wls: float
    aic: float
    bic: float
    std_errors: dict[str, float]
    rel_std_errors: dict[str, float]
    correlations: list[list[float]]
    undetermined: list[str]
    at_bounds: list[str]
    evaluations: int
    wall_time_s: float
    starts: int
    discretisation_error: float
    forces: list[np.ndarray] = field(repr=False, default_factory=list)
    weighting: str = "peak"
    jacobian: str = "exact"
    theta: np.ndarray | None = field(repr=False, default=None)
    posterior: dict | None = None
    branches: int | None = None
    hints: dict[str, str] = field(default_factory=dict)
    """Undetermined parameter -> which curve would pin it (:mod:`tissuesim.fit.pinning`)."""
    regularisation: dict | None = None
    """A regularised fit's smoothness penalty, how it was chosen and the effective number
    of parameters (:mod:`tissuesim.fit.spectrum`); None for the others."""

    def summary(self) -> dict:
        out = {
            "model": self.model.name,
            "params": self.model.as_dict(),
            "optimizer": self.optimizer,
            "cost": self.cost,
            "weighting": self.weighting,
            "jacobian": self.jacobian,
            "rmse_sum_N": self.rmse_sum_N,
            "wls": self.wls,
            "aic": self.aic,
            "bic": self.bic,
            "curves": [vars(c) for c in self.curves],
            "std_errors": self.std_errors,
            "rel_std_errors": self.rel_std_errors,
            "correlations": {"names": list(self.std_errors), "matrix": self.correlations},
            "undetermined": self.undetermined,
            "undetermined_hints": self.hints,
            "at_bounds": self.at_bounds,
            "evaluations": self.evaluations,
            "wall_time_s": self.wall_time_s,
            "starts": self.starts,
            "discretisation_error_fraction_of_peak": self.discretisation_error,
        }
        if self.regularisation is not None:
            out["regularisation"] = self.regularisation
        if self.posterior is not None:
            out["posterior"] = self.posterior
        return out


def curve_errors(c, f: np.ndarray) -> CurveFit:
    """Errors of model forces ``f`` [N] against curve ``c``'s measured ones."""
    r = f - c.f
    rmse = float(np.sqrt(np.mean(r**2)))
    window = c.small_strain()
    modulus = error = None
    if window is not None:
        modulus = small_strain_modulus(c.x[window], c.f[window])
        error = small_strain_modulus(c.x[window], f[window]) / modulus - 1.0
    return CurveFit(
        name=c.name,
        samples=c.samples,
        peak_force_N=c.peak,
        rmse_N=rmse,
        rmse_fraction_of_peak=rmse / c.peak,
        max_error_fraction_of_peak=float(np.max(np.abs(r)) / c.peak),
        ideal_step=c.ideal_step,
        small_strain_modulus_N_per_m=modulus,
        small_strain_modulus_error=error,
    )


def information_criteria(curves, forces, parameters: float) -> tuple[float, float]:
    """AIC and BIC of model ``forces`` [N] on ``curves`` with ``parameters`` (effective
    ones for a regularised fit), from the residuals in fractions of each curve's peak."""
    e = np.concatenate([(f - c.f) / c.peak for c, f in zip(curves, forces, strict=True)])
    n_obs, log_mean = e.size, math.log(float(e @ e) / e.size)
    return n_obs * log_mean + 2 * parameters, n_obs * log_mean + parameters * math.log(n_obs)


def build(obj: Objective, theta, optimizer, cost, starts, wall, jacobian) -> FitResult:
    """The :class:`FitResult` of ``theta`` (log-parameters) on ``obj``'s curves."""
    space, curves = obj.space, obj.curves
    params = space.params(theta)
    forces = [f[:, 0] for f in obj.forces(theta)]
    per_curve = [curve_errors(c, f) for c, f in zip(curves, forces, strict=True)]
    aic, bic = information_criteria(curves, forces, space.size)
    wres, jac = (
        obj.residuals_and_jacobian(theta)
        if jacobian == "exact"
        else (obj.residuals(theta)[0], obj.jacobian(theta))
    )
    rel_se, corr, flat = gauss_newton(jac, wres)
    names = list(space.names)
    undet = undetermined(names, rel_se, flat)
    values = np.exp(theta)
    at_bounds = [
        n
        for n, th, lo, hi in zip(names, theta, space.lower, space.upper, strict=True)
        if th - lo < 1e-3 or hi - th < 1e-3
    ]
    return FitResult(
        model=params,
        optimizer=optimizer,
        cost=cost,
        curves=per_curve,
        rmse_sum_N=float(sum(c.rmse_N for c in per_curve)),
        wls=float(wres @ wres),
        aic=aic,
        bic=bic,
        std_errors={n: float(v * s) for n, v, s in zip(names, values, rel_se, strict=True)},
        rel_std_errors={n: float(s) for n, s in zip(names, rel_se, strict=True)},
        correlations=np.round(corr, 6).tolist(),
        undetermined=undet,
        hints=pinning.hints(undet, params.as_dict(), curves),
        at_bounds=at_bounds,
        evaluations=obj.evaluations,
        wall_time_s=wall,
        starts=starts,
        discretisation_error=discretisation_error(params, curves, forces),
        forces=forces,
        weighting=obj.weighting,
        jacobian=jacobian,
        theta=np.asarray(theta, dtype=float),
    )


def discretisation_error(params: ModelParams, curves, forces) -> float:
    """Largest change of the fitted forces, as a fraction of peak, when the step is quartered."""
    worst = 0.0
    for c, f in zip(curves, forces, strict=True):
        fine = np.interp(
            np.arange(4 * (c.t_sim.size - 1) + 1) / 4, np.arange(c.t_sim.size), c.t_sim
        )
        x = np.interp(fine, c.t_sim, c.x_sim)
        if c.ideal_step:
            x = np.full_like(fine, c.x_sim[0])
        ff = batch_forces(type(params), [params], fine, x)[4 * c.at, 0]
        worst = max(worst, float(np.max(np.abs(ff - f)) / c.peak))
    return worst
