"""Parameter identification from measured force curves (thesis sections 4.2, 4.3.2, 6.3.2).

One concept per module: :mod:`~tissuesim.fit.curves` (curve preparation),
:mod:`~tissuesim.fit.space` (the parameter space and its bounds),
:mod:`~tissuesim.fit.objective` (weighted residuals and their exact Jacobian),
:mod:`~tissuesim.fit.optimizers` (least squares, Nelder-Mead, :func:`fit`),
:mod:`~tissuesim.fit.uncertainty` (Gauss-Newton), :mod:`~tissuesim.fit.results`,
:mod:`~tissuesim.fit.posterior` (ensemble MCMC),
:mod:`~tissuesim.fit.validation` (leave-one-curve-out) and
:mod:`~tissuesim.fit.spectrum` (the regularised spectra: penalised non-negative least
squares, the smoothness by leave-one-curve-out). docs/fitting.md describes the costs,
weightings, priors and the validation.
"""

from tissuesim.fit.curves import MAX_SIM_DT, SMALL_STRAIN, FitCurve, loading_end, prepare
from tissuesim.fit.objective import WEIGHTINGS, Objective
from tissuesim.fit.optimizers import JACOBIANS, fit, fit_all
from tissuesim.fit.results import CurveFit, FitResult
from tissuesim.fit.space import Space, fit_order, make_space
from tissuesim.fit.uncertainty import UNDETERMINED_REL_SE
from tissuesim.rheology import GeneralizedMaxwell, ModelParams, model_class

FIT_ORDER = fit_order()
"""Models fitted by ``--model all``, simplest first (derived from ``rheology.MODELS``)."""

GM_BRANCHES = GeneralizedMaxwell.default_branches
"""Branches of the generalized Maxwell model when it is fitted."""


def fit_names(model: type[ModelParams], branches: int | None = None) -> tuple[str, ...]:
    """The names of ``model``'s fitted parameters."""
    return model.parameter_names(branches)


__all__ = [
    "FIT_ORDER",
    "GM_BRANCHES",
    "JACOBIANS",
    "MAX_SIM_DT",
    "SMALL_STRAIN",
    "UNDETERMINED_REL_SE",
    "WEIGHTINGS",
    "CurveFit",
    "FitCurve",
    "FitResult",
    "Objective",
    "Space",
    "fit",
    "fit_all",
    "fit_names",
    "fit_order",
    "loading_end",
    "make_space",
    "model_class",
    "prepare",
]
