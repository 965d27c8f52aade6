"""Leave-one-curve-out validation: how well a model predicts a curve it was not fitted to.

For each curve, the model is fitted to all the others and the fit predicts the
one left out (simulated under its own measured depth history). A model that
is good on its own curves but predicts another rate or a relaxation poorly
shows it here, where the information criteria (AIC, BIC) only count
parameters.
"""

from dataclasses import dataclass

import numpy as np

from tissuesim.errors import ParameterError
from tissuesim.fit.curves import FitCurve
from tissuesim.fit.objective import batch_forces
from tissuesim.fit.optimizers import fit
from tissuesim.rheology import ModelParams, model_class


@dataclass
class LeftOut:
    """One left-out curve: its prediction error by the fit to the others.

    Attributes:
        rmse_N: root-mean-square prediction error [N]; ``rmse_fraction_of_peak`` over the
            curve's peak force.
        params: the parameters fitted to the other curves (SI).
        regularisation: a regularised fit's penalty and effective number of parameters
            (:attr:`FitResult.regularisation`); None for the others.
    """

    name: str
    rmse_N: float
    rmse_fraction_of_peak: float
    max_error_fraction_of_peak: float
    params: dict[str, float]
    regularisation: dict | None = None


@dataclass
class Validation:
    """Leave-one-out result of one model; ``predictive_error`` is the mean over the left-out
    curves of their RMSE as a fraction of peak, ``worst_error`` the largest (the ranking
    key, :func:`rank`)."""

    model: str
    left_out: list[LeftOut]

    @property
    def predictive_error(self) -> float:
        return float(np.mean([c.rmse_fraction_of_peak for c in self.left_out]))

    @property
    def worst_error(self) -> float:
        return float(np.max([c.rmse_fraction_of_peak for c in self.left_out]))

    def summary(self) -> dict:
        return {
            "model": self.model,
            "predictive_error_fraction_of_peak": self.predictive_error,
            "worst_error_fraction_of_peak": self.worst_error,
            "left_out": [vars(c) for c in self.left_out],
        }


def rank(validations: list[Validation]) -> list[Validation]:
    """Best first, by the worst left-out curve's RMSE (a simulator is used at rates it was
    not fitted to: it is as good as its worst prediction); ties by the mean."""
    return sorted(validations, key=lambda v: (v.worst_error, v.predictive_error))


def predict(params: ModelParams, curve: FitCurve) -> np.ndarray:
    """Forces [N] of ``params`` at ``curve``'s fitted samples, under its depth history."""
    return batch_forces(type(params), [params], curve.t_sim, curve.x_sim)[curve.at, 0]


def leave_one_out(model: str | type[ModelParams], curves: list[FitCurve], **fit_kw) -> Validation:
    """Fit ``model`` to every subset of ``curves`` missing one, predict the missing one.

    ``fit_kw`` go to :func:`tissuesim.fit.fit` (optimizer, weighting, starts, seed, ...).

    Raises:
        ParameterError: fewer than two curves.
    """
    cls = model_class(model) if isinstance(model, str) else model
    if len(curves) < 2:
        raise ParameterError("validate", "leave-one-out needs at least two curves")
    out = []
    for i, c in enumerate(curves):
        r = fit(cls, curves[:i] + curves[i + 1 :], **fit_kw)
        err = predict(r.model, c) - c.f
        rmse = float(np.sqrt(np.mean(err**2)))
        out.append(
            LeftOut(
                name=c.name,
                rmse_N=rmse,
                rmse_fraction_of_peak=rmse / c.peak,
                max_error_fraction_of_peak=float(np.max(np.abs(err)) / c.peak),
                params=r.model.as_dict(),
                regularisation=r.regularisation,
            )
        )
    return Validation(model=cls.name, left_out=out)
