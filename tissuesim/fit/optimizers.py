"""The two optimisers and the fitting entry points.

``nm`` is Nelder-Mead, the thesis's fminsearch, from one start (the baseline);
``lsq`` is scipy's bounded trust-region least squares with a multi-start. Many
parameter sets are simulated at once on the engine's element axis: the random
screening of starting points is one batch; the Jacobian is exact (the
kernel's sensitivities, one simulation) or, with ``jacobian="fd"``, forward
differences in one batch of p + 1 sets.

Costs: ``rmse``, the thesis's sum over curves of each curve's RMSE [N]; ``wls``,
the sum of squared weighted residuals (:mod:`tissuesim.fit.objective`).
"""

import time

import numpy as np
from scipy.optimize import least_squares, minimize
from threadpoolctl import threadpool_limits

from tissuesim.errors import ParameterError
from tissuesim.fit.curves import FitCurve
from tissuesim.fit.objective import WEIGHTINGS, Objective
from tissuesim.fit.results import FitResult, build
from tissuesim.fit.space import fit_order, make_space
from tissuesim.rheology import ModelParams, model_class

JACOBIANS = ("exact", "fd")

BLAS_THREADS = 1
"""BLAS threads while fitting: the solver's matrices are small (samples x parameters),
and a second thread costs far more than it brings (the SVD of a 1210 x 8 Jacobian,
measured on 2 busy cores: 0.09 ms on one thread, 7.3 ms on two)."""


def fit(
    model: str | type[ModelParams],
    curves: list[FitCurve],
    optimizer: str = "lsq",
    cost: str | None = None,
    starts: int = 4,
    screen: int = 64,
    seed: int = 0,
    weighting: str = "peak",
    jacobian: str = "exact",
    branches: int | None = None,
    max_evaluations: int = 200,
    tolerance: float = 1e-8,
) -> FitResult:
    """Fit ``model`` to all ``curves`` at once.

    A regularised spectrum (``qlv-spectrum``, ``nonlinear-wiechert-spectrum``) has its
    own solver (:func:`tissuesim.fit.spectrum.fit_spectrum`: penalised non-negative least
    squares, the smoothness by leave-one-curve-out); it takes ``weighting`` and ignores
    the optimiser's settings (optimizer, cost, starts, jacobian, budget, tolerance).

    Args:
        optimizer: ``lsq`` (bounded least squares, multi-start) or ``nm``
            (Nelder-Mead from the heuristic start, the thesis's baseline).
        cost: ``wls`` or ``rmse`` (default: ``wls`` for lsq, ``rmse`` for nm);
            least squares can only minimise ``wls``.
        starts: local least-squares runs, from the best of ``screen`` random
            sets (log-uniform within the bounds) plus the heuristic start.
        seed: seed of the random screening.
        weighting: ``peak``, ``relative`` or ``log`` (:mod:`tissuesim.fit.objective`).
        jacobian: ``exact`` (the kernel's sensitivities; forward differences for
            a model without them) or ``fd`` (forward differences).
        branches: relaxation branches of a model whose number is free (default:
            the model's own).
        max_evaluations: residual evaluations allowed per least-squares start.
        tolerance: least squares' relative tolerances on the cost, step and gradient.

    Raises:
        ParameterError: unknown model, optimiser, cost, weighting or Jacobian.
    """
    cls = model_class(model) if isinstance(model, str) else model
    if optimizer not in ("lsq", "nm"):
        raise ParameterError("optimizer", f"must be 'lsq' or 'nm', got {optimizer!r}")
    cost = cost or ("wls" if optimizer == "lsq" else "rmse")
    if cost not in ("wls", "rmse"):
        raise ParameterError("cost", f"must be 'wls' or 'rmse', got {cost!r}")
    if optimizer == "lsq" and cost != "wls":
        raise ParameterError("cost", "least squares minimises 'wls'; use --optimizer nm for 'rmse'")
    if weighting not in WEIGHTINGS:
        raise ParameterError(
            "weighting", f"must be one of {', '.join(WEIGHTINGS)}, got {weighting!r}"
        )
    if jacobian not in JACOBIANS:
        raise ParameterError("jacobian", f"must be 'exact' or 'fd', got {jacobian!r}")
    if not curves:
        raise ParameterError("curve", "give at least one curve to fit")
    if getattr(cls, "regularised", False):  # its own solver: penalised NNLS, lambda by LOO
        from tissuesim.fit.spectrum import fit_spectrum

        if branches is not None:
            cls.parameter_names(branches)  # refused: the grid rule sets the terms
        with threadpool_limits(BLAS_THREADS, user_api="blas"):
            return fit_spectrum(curves, weighting, model=cls)
    t0 = time.perf_counter()
    space = make_space(cls, curves, branches)
    obj = Objective(space, curves, weighting)
    used_jac = jacobian if obj.exact else "fd"
    with threadpool_limits(BLAS_THREADS, user_api="blas"):
        if optimizer == "lsq":
            theta, used = _least_squares(
                obj, starts, screen, seed, used_jac, max_evaluations, tolerance
            )
        else:
            theta, used = _nelder_mead(obj, cost), 1
        result = build(obj, theta, optimizer, cost, used, time.perf_counter() - t0, used_jac)
    result.branches = branches
    return result


def _least_squares(
    obj: Objective, starts: int, screen: int, seed: int, jacobian: str, max_nfev: int, tol: float
) -> tuple[np.ndarray, int]:
    space = obj.space
    rng = np.random.default_rng(seed)
    cands = rng.uniform(space.lower, space.upper, size=(max(screen, 0), space.size))
    cands = np.vstack([space.start, cands])
    wls = np.sum(obj.residuals(cands) ** 2, axis=1)
    order = np.argsort(wls)[: max(starts, 1)]

    if jacobian == "exact":  # residuals and Jacobian from one run with sensitivities

        def fun(th: np.ndarray) -> np.ndarray:
            return obj.residuals_and_jacobian(th)[0]

        def jac(th: np.ndarray) -> np.ndarray:
            return obj.residuals_and_jacobian(th)[1]
    else:
        cache: dict[bytes, np.ndarray] = {}

        def fun(th: np.ndarray) -> np.ndarray:
            key = th.tobytes()
            if key not in cache:
                cache.clear()
                cache[key] = obj.residuals(th)[0]
            return cache[key]

        def jac(th: np.ndarray) -> np.ndarray:
            return obj.jacobian(th)

    best, best_cost = None, np.inf
    for i in order:
        x0 = np.clip(cands[i], space.lower + 1e-9, space.upper - 1e-9)
        sol = least_squares(
            fun,
            x0,
            jac=jac,
            bounds=(space.lower, space.upper),
            method="trf",
            x_scale=1.0,
            ftol=tol,
            xtol=tol,
            gtol=tol,
            max_nfev=max_nfev,
        )
        if sol.cost < best_cost:
            best, best_cost = sol.x, sol.cost
    return best, len(order)


def _nelder_mead(obj: Objective, cost: str) -> np.ndarray:
    space = obj.space

    def f(th: np.ndarray) -> float:
        th = space.clip(th)
        if cost == "rmse":
            return float(obj.rmse_sum(th)[0])
        return float(np.sum(obj.residuals(th)[0] ** 2))

    n = space.size
    # fminsearch's defaults: 200 n evaluations, tolerances 1e-4 (on log-parameters here)
    scale = f(space.start)
    sol = minimize(
        f,
        space.start,
        method="Nelder-Mead",
        options={
            "maxfev": 200 * n,
            "maxiter": 200 * n,
            "xatol": 1e-4,
            "fatol": 1e-4 * scale,
            "adaptive": n > 4,
        },
    )
    return space.clip(sol.x)


def fit_all(curves: list[FitCurve], optimizer: str = "lsq", **kw) -> list[FitResult]:
    """Fit every registered model, simplest first (:func:`fit_order`), ranked by BIC
    (best first)."""
    results = [fit(name, curves, optimizer, **kw) for name in fit_order()]
    return sorted(results, key=lambda r: r.bic)
