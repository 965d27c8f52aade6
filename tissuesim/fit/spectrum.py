"""Fitting a regularised discrete relaxation spectrum (``qlv-spectrum``,
``nonlinear-wiechert-spectrum``).

Both models have many fixed relaxation times (the grid of
:func:`tissuesim.rheology.qlv_spectrum.spectrum_times`) and are linear in their
non-negative weights ``c`` once their one or two exponents are given:

- ``qlv-spectrum`` (exponent ``B``): with ``sigma(x) = e^(B x) - 1``,
  ``F = c_inf sigma(x(t)) + sum_i c_i h_i(t)``, ``h_i = int e^(-(t - s)/tau_i)
  dsigma(x(s))``, ``c_inf = A g_inf``, ``c_i = A g_i`` [N]; each column ``h_i`` is the
  compiled QLV step of one term with ``A = g_i = 1``
  (:func:`tissuesim.rheology.kernel.qlv_run`);
- ``nonlinear-wiechert-spectrum`` (exponents ``kappa`` of the branches, ``kappa0`` of the
  equilibrium spring): ``F = k0 x e^(kappa0 x) + sum_j k_j d_j e^(kappa d_j)``, where
  ``d_j`` follows ``d_j' = x' - d_j e^(kappa d_j) / tau_j`` whatever ``k_j``; each column
  is the compiled engine's force of one branch with ``k_j = 1``, ``b_j = tau_j``, under
  the curve's own depth history; ``k0``'s column ``x e^(kappa0 x)`` is a closed form.

The fit is a variable projection (Golub & Pereyra, SIAM J. Numer. Anal. 10, 1973):

- inner: for given exponents, the weights by non-negative least squares
  (Lawson-Hanson, ``scipy.optimize.nnls``) on the augmented system
  ``[W H; sqrt(lam) / F_ref [0 D]] c = [W f; 0]``, ``W`` the fit's weighting
  (:mod:`tissuesim.fit.objective`; the ``log`` weighting linearised at the data,
  ``1 / sqrt(eps^2 + f^2)``), ``D`` the second difference along the grid (a smooth
  spectrum in ``ln tau``; the equilibrium weight is not in it), ``F_ref`` the largest peak
  force of the curves (so ``lam`` is dimensionless: the penalty is on the spectrum as
  fractions of that force). Each curve's weighted columns enter through their QR
  factors, ``|W_j H_j c - W_j f_j|^2 = |R_j c - z_j|^2 + rho_j``;
- outer: the exponents minimise the penalised cost, searched in their logarithms over
  :data:`EXPONENT_BOUNDS`: a scan of :data:`SCAN` points, golden section on the
  :data:`FINE` points of each scan interval about every local minimum of the scan
  (points that every fit of the cross-validation shares; later fits of the same curves
  start from the last optimum), and, in the final fit, Brent's method between the best
  point's neighbours. With two exponents the search is nested: ``kappa0`` (a closed-form
  column: no simulation) is searched for every ``kappa`` (whose columns are simulated);
- the smoothness ``lam`` from :data:`LAMBDAS` by leave-one-curve-out over the fitted
  curves: for every ``lam``, each curve is predicted by the fit to the others (on the
  grid and force scale of all of them), and the ``lam`` of the smallest mean left-out
  cost (its weighted mean square) wins, the larger on a tie; with one curve, by
  generalised cross-validation (Craven & Wahba, Numer. Math. 31, 1979) over its samples.
  The model is then fitted to every curve at that ``lam``.

Reported: the effective number of parameters ``e + tr(H_S)`` (the ``e`` exponents and the
trace of the penalised hat matrix on the positive weights; Hastie & Tibshirani,
*Generalized Additive Models*, 1990, section 3.5), used by the information criteria; the
Gauss-Newton standard errors of the elastic law's parameters with the spectrum's shape
held (``A, B``; ``k0, kappa0, kappa``: the weights, set by the penalty as much as by the
data, have none); the chosen ``lam`` and every ``lam``'s cross-validation cost.
"""

import math
import time
from collections import OrderedDict

import numpy as np
from scipy.optimize import minimize_scalar, nnls

from tissuesim.errors import ParameterError
from tissuesim.fit import pinning
from tissuesim.fit.curves import FitCurve
from tissuesim.fit.objective import REL_FLOOR, WEIGHTINGS, Objective
from tissuesim.fit.results import (
    FitResult,
    curve_errors,
    discretisation_error,
    information_criteria,
)
from tissuesim.fit.space import Space
from tissuesim.fit.uncertainty import gauss_newton, undetermined
from tissuesim.rheology import Network, kernel
from tissuesim.rheology.qlv_spectrum import G_INF_FLOOR, SpectrumQLV, spectrum_times
from tissuesim.rheology.wiechert_spectrum import SpectrumWiechert
from tissuesim.simulate import simulate_batch_or_nan

LAMBDAS = np.logspace(-10.0, 2.0, 13)
"""Smoothness penalties tried (dimensionless, module docstring): one per decade, from
far below the noise of a 0.1 %-of-peak curve (plain non-negative least squares) to a
spectrum straight along the grid."""

EXPONENT_BOUNDS = (1e-3, 30.0)
"""Bounds of an exponent times the deepest indentation (the fit's bounds for ``B`` and
``kappa``)."""

SCAN = 16
"""Points of the scan in an exponent's logarithm over :data:`EXPONENT_BOUNDS`."""

FINE = 128
"""Divisions of a scan interval on which the cross-validation's fits search an exponent
(golden section on the points, which every fit shares: 0.5 % steps); the final fit then
refines it by Brent's method to :data:`TOL`."""

TOL = 1e-6
"""Brent's tolerance on an exponent's logarithm in the final fit."""

CACHE = 512
"""Branch factors (``nonlinear-wiechert-spectrum``: one curve at one ``kappa``) kept."""


class _QLVFamily:
    """``qlv-spectrum``: one exponent ``B``; the equilibrium weight at least the floor."""

    exponents = ("B",)
    floor = G_INF_FLOOR
    stiffnesses = False  # the weights are forces [N]

    def __init__(self, prob: "SpectrumProblem"):
        self.prob = prob
        self._factors: dict[tuple[int, float], tuple[np.ndarray, np.ndarray, float]] = {}

    def columns(self, j: int, theta: tuple[float, ...]) -> np.ndarray:
        self.prob.evaluations += 1
        return qlv_unit_responses(self.prob.curves[j], theta[0], self.prob.tau)

    def factors(self, j: int, theta: tuple[float, ...]):
        key = (j, theta[0])
        if key not in self._factors:
            prob = self.prob
            m = self.columns(j, theta) * prob.w[j][:, None]
            self._factors[key] = _qr_factors(m, prob.curves[j].f * prob.w[j])
        return self._factors[key]

    def build(self, theta: tuple[float, ...], c: np.ndarray) -> SpectrumQLV:
        return SpectrumQLV.from_weights(theta[0], c[0], c[1:], self.prob.tau)

    def law_columns(self, theta, c) -> tuple[dict[str, float], np.ndarray]:
        """The elastic law's values and d F / d ln p of each, ``(samples, 2)`` unweighted."""
        idx = range(len(self.prob.curves))
        b, step = theta[0], 1e-4
        f = np.concatenate([self.columns(j, theta) @ c for j in idx])
        up = np.concatenate([self.columns(j, (b * math.exp(step),)) @ c for j in idx])
        down = np.concatenate([self.columns(j, (b * math.exp(-step),)) @ c for j in idx])
        model = self.build(theta, c)
        return {"A": model.A, "B": model.B}, np.column_stack([f, (up - down) / (2 * step)])


class _WiechertFamily:
    """``nonlinear-wiechert-spectrum``: ``kappa`` (simulated columns) and ``kappa0`` (a
    closed-form column); the equilibrium weight free to be 0."""

    exponents = ("kappa", "kappa0")
    floor = 0.0
    stiffnesses = True  # the weights are stiffnesses [N/m]

    def __init__(self, prob: "SpectrumProblem"):
        self.prob = prob
        self._branches: OrderedDict = OrderedDict()

    def branch_columns(self, j: int, kappa: float) -> np.ndarray:
        self.prob.evaluations += 1
        return wiechert_unit_responses(self.prob.curves[j], kappa, self.prob.tau)

    def columns(self, j: int, theta: tuple[float, ...]) -> np.ndarray:
        kappa, kappa0 = theta
        x = self.prob.curves[j].x
        return np.column_stack([x * np.exp(kappa0 * x), self.branch_columns(j, kappa)])

    def _branch_factors(self, j: int, kappa: float):
        """``Q, R`` of curve ``j``'s weighted branch columns, ``Q^T f`` and the data's part
        outside them (the data weighted)."""
        key = (j, kappa)
        if key in self._branches:
            self._branches.move_to_end(key)
            return self._branches[key]
        prob = self.prob
        q, r = np.linalg.qr(self.branch_columns(j, kappa) * prob.w[j][:, None])
        f = prob.curves[j].f * prob.w[j]
        zf = q.T @ f
        out = (q, r, zf, f - q @ zf)
        self._branches[key] = out
        if len(self._branches) > CACHE:
            self._branches.popitem(last=False)
        return out

    def factors(self, j: int, theta: tuple[float, ...]):
        """The branches' QR extended by the equilibrium column (first): ``v = Q a + beta q``
        with ``q`` orthogonal to ``Q``, so ``[v, M_b] = [Q q] [[a, R], [beta, 0]]``."""
        kappa, kappa0 = theta
        q, r, zf, f_perp = self._branch_factors(j, kappa)
        x = self.prob.curves[j].x
        v = x * np.exp(kappa0 * x) * self.prob.w[j]
        a = q.T @ v
        v_perp = v - q @ a
        beta = float(np.linalg.norm(v_perp))
        n = r.shape[0]
        rr = np.zeros((n + 1, n + 1))
        rr[:n, 0], rr[:n, 1:], rr[n, 0] = a, r, beta
        if beta > 0:
            unit = v_perp / beta
            zeta = float(unit @ f_perp)
            rest = f_perp - zeta * unit
        else:
            zeta, rest = 0.0, f_perp
        return rr, np.concatenate([zf, [zeta]]), float(rest @ rest)

    def build(self, theta: tuple[float, ...], c: np.ndarray) -> SpectrumWiechert:
        kappa, kappa0 = theta
        return SpectrumWiechert(
            k0=float(c[0]),
            kappa0=float(kappa0),
            kappa=float(kappa),
            k=tuple(float(v) for v in c[1:]),
            tau=tuple(float(v) for v in self.prob.tau),
        )

    def law_columns(self, theta, c) -> tuple[dict[str, float], np.ndarray]:
        """``k0, kappa0, kappa`` and d F / d ln p of each, ``(samples, 3)`` unweighted."""
        kappa, kappa0 = theta
        idx, step = range(len(self.prob.curves)), 1e-4
        x = np.concatenate([self.prob.curves[j].x for j in idx])
        spring = c[0] * x * np.exp(kappa0 * x)
        up = np.concatenate([self.branch_columns(j, kappa * math.exp(step)) @ c[1:] for j in idx])
        down = np.concatenate(
            [self.branch_columns(j, kappa * math.exp(-step)) @ c[1:] for j in idx]
        )
        cols = np.column_stack([spring, spring * kappa0 * x, (up - down) / (2 * step)])
        return {"k0": float(c[0]), "kappa0": kappa0, "kappa": kappa}, cols


FAMILIES = {SpectrumQLV: _QLVFamily, SpectrumWiechert: _WiechertFamily}


class SpectrumProblem:
    """The curves of one fit, their weights, the grid, and the model family's columns.

    ``evaluations`` counts column sets simulated (one curve at one exponent).
    """

    def __init__(self, curves: list[FitCurve], weighting: str = "peak", model: type = SpectrumQLV):
        if weighting not in WEIGHTINGS:
            raise ParameterError(
                "weighting", f"must be one of {', '.join(WEIGHTINGS)}, got {weighting!r}"
            )
        if model not in FAMILIES:
            raise ParameterError("model", f"{model.name!r} is not a regularised spectrum")
        self.curves = curves
        self.weighting = weighting
        self.tau = spectrum_times(max(float(c.t_sim[-1] - c.t_sim[0]) for c in curves))
        self.f_ref = max(c.peak for c in curves)
        peak_x = max(float(np.max(np.abs(c.x_sim))) for c in curves)
        self.p_scale = (peak_x if FAMILIES[model].stiffnesses else 1.0) / self.f_ref
        """Penalty per unit weight [1/N or m/N]: the weights as fractions of the force scale
        (a stiffness times the deepest indentation)."""
        lo, hi = (math.log(v / peak_x) for v in EXPONENT_BOUNDS)
        self.fine = np.linspace(lo, hi, (SCAN - 1) * FINE + 1)
        """Logarithms of the exponents [ln(1/m)] the searches visit."""
        self.w = []
        for c in curves:
            root_n = math.sqrt(c.samples)
            if weighting == "peak":
                self.w.append(np.full(c.samples, 1.0 / (c.peak * root_n)))
            elif weighting == "relative":
                self.w.append(1.0 / (np.maximum(np.abs(c.f), REL_FLOOR * c.peak) * root_n))
            else:  # log, linearised at the data
                self.w.append(1.0 / (np.hypot(REL_FLOOR * c.peak, c.f) * root_n))
        n = self.tau.size
        self.d = np.zeros((n - 2, n + 1))  # second difference of c_1..c_N (c_0 free)
        for k in range(n - 2):
            self.d[k, k + 1 : k + 4] = (1.0, -2.0, 1.0)
        self.evaluations = 0
        self._hints: dict[tuple, int] = {}
        self.family = FAMILIES[model](self)

    @property
    def size(self) -> int:
        """Weights: the equilibrium and one per relaxation time."""
        return self.tau.size + 1

    def columns(self, j: int, theta: tuple[float, ...]) -> np.ndarray:
        """Curve ``j``'s unit responses ``(samples, 1 + N)`` at its fitted samples for the
        exponents ``theta`` (the family's order), unweighted."""
        return self.family.columns(j, theta)

    def factors(self, j: int, theta: tuple[float, ...]):
        """``R_j, z_j, rho_j`` of curve ``j``'s weighted columns (module docstring)."""
        return self.family.factors(j, theta)

    def system(self, theta: tuple[float, ...], idx: list[int]):
        """The stacked factors of curves ``idx``: ``|R c - z|^2 + rho`` is their weighted
        sum of squares."""
        parts = [self.factors(j, theta) for j in idx]
        r = np.vstack([p[0] for p in parts])
        z = np.concatenate([p[1] for p in parts])
        return r, z, math.fsum(p[2] for p in parts)

    def solve(self, theta: tuple[float, ...], lam: float, idx: list[int]):
        """Weights ``c`` (the equilibrium's first) at ``theta`` and ``lam`` on curves
        ``idx``, and the penalised cost (weighted sum of squares plus penalty)."""
        r, z, rho = self.system(theta, idx)
        c = penalised_nnls(r, z, math.sqrt(lam) * self.p_scale * self.d, self.family.floor)
        res = r @ c - z
        p = self.d @ c * self.p_scale
        return c, float(res @ res) + rho + lam * float(p @ p)

    def _search(self, cost, refine: bool, key: tuple | None = None) -> tuple[float, float]:
        """``(u, cost)`` minimising ``cost(u)`` over the fine points, then with ``refine``
        Brent's method between the best point's neighbours. The first search of a ``key``
        scans and takes golden section about every local minimum of the scan (the best
        wins); a later one starts at
        that key's last optimum (the same curves at the next penalty) and walks downhill
        in doubling steps until the middle of three points is the lowest, then golden
        section between them."""
        fine = self.fine
        cached: dict[int, float] = {}

        def at(k: int) -> float:
            if k not in cached:
                cached[k] = cost(float(fine[k]))
            return cached[k]

        last = fine.size - 1
        if key is None or key not in self._hints:
            scan = list(range(0, fine.size, FINE))
            costs = [at(i) for i in scan]
            lows = [  # every local minimum of the scan (the profile need not be unimodal)
                scan[n]
                for n in range(len(scan))
                if (n == 0 or costs[n] <= costs[n - 1])
                and (n == len(scan) - 1 or costs[n] <= costs[n + 1])
            ]
            k = min(
                (_golden_index(at, max(i - FINE, 0), min(i + FINE, last)) for i in lows), key=at
            )
        else:
            k, step = self._hints[key], 4
            while True:
                a, b = max(k - step, 0), min(k + step, last)
                if a < k and at(a) < at(k) and at(a) <= at(b):
                    k, step = a, 2 * step
                elif b > k and at(b) < at(k):
                    k, step = b, 2 * step
                else:
                    k = _golden_index(at, a, b)
                    break
        if key is not None:
            self._hints[key] = k
        u, best = float(fine[k]), at(k)
        if refine:
            lo, hi = fine[max(k - 1, 0)], fine[min(k + 1, last)]
            sol = minimize_scalar(cost, bounds=(lo, hi), method="bounded", options={"xatol": TOL})
            if sol.fun < best:
                u, best = float(sol.x), float(sol.fun)
        return u, best

    def fit_exponents(self, lam: float, idx: list[int], refine: bool = False):
        """The exponents ``theta`` minimising the penalised cost on curves ``idx``, and
        their weights (module docstring: the search; warm started, for the same curves, at
        the last penalty's optimum)."""
        key = tuple(idx)
        if len(self.family.exponents) == 1:
            u, _ = self._search(lambda v: self.solve((math.exp(v),), lam, idx)[1], refine, (key, 0))
            theta: tuple[float, ...] = (math.exp(u),)
        else:
            inner: dict[float, float] = {}

            def profile(v: float) -> float:  # the branches' exponent, kappa0 searched
                u0, best = self._search(
                    lambda w: self.solve((math.exp(v), math.exp(w)), lam, idx)[1],
                    refine,
                    (key, 1),
                )
                inner[v] = u0
                return best

            u, _ = self._search(profile, refine, (key, 0))
            if u not in inner:
                profile(u)
            theta = (math.exp(u), math.exp(inner[u]))
        return theta, self.solve(theta, lam, idx)[0]

    def left_out_cost(self, lam: float, i: int) -> float:
        """Weighted mean square of curve ``i`` predicted by the fit to the others."""
        others = [j for j in range(len(self.curves)) if j != i]
        theta, c = self.fit_exponents(lam, others)
        r, z, rho = self.factors(i, theta)
        res = r @ c - z
        return float(res @ res) + rho

    def gcv(self, lam: float) -> float:
        """Generalised cross-validation of the single curve's fit at ``lam``."""
        theta, c = self.fit_exponents(lam, [0])
        r, z, rho = self.system(theta, [0])
        res = r @ c - z
        n = self.curves[0].samples
        dof = hat_trace(r, math.sqrt(lam) * self.p_scale * self.d, c > 0)
        return n * (float(res @ res) + rho) / max(n - dof, 1.0) ** 2


def _golden_index(f, a: int, b: int) -> int:
    """The index in ``a..b`` minimising ``f`` (unimodal there), by golden section on the
    integers (``f`` cached by the caller)."""
    ratio = (math.sqrt(5.0) - 1.0) / 2.0
    while b - a > 3:
        m1 = b - round(ratio * (b - a))
        m2 = a + round(ratio * (b - a))
        if m1 >= m2:
            m1, m2 = m2 - 1, m2
        if f(m1) <= f(m2):
            b = m2
        else:
            a = m1
    return min(range(a, b + 1), key=f)


def _qr_factors(m: np.ndarray, f: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    """``R, z, rho`` with ``|m c - f|^2 = |R c - z|^2 + rho``."""
    q, r = np.linalg.qr(m)
    z = q.T @ f
    rest = f - q @ z
    return r, z, float(rest @ rest)


def qlv_unit_responses(curve: FitCurve, b: float, tau: np.ndarray) -> np.ndarray:
    """``(samples, 1 + N)``: ``e^(b x) - 1`` and the QLV term of each ``tau`` [s] with
    ``A = g = 1``, under ``curve``'s simulated history, at its fitted samples."""
    n = tau.size + 1
    t = np.ascontiguousarray(curve.t_sim, dtype=float)
    x = np.ascontiguousarray(np.broadcast_to(curve.x_sim[:, None], (t.size, n)))
    g_inf = np.zeros(n)
    g_inf[0] = 1.0
    g = np.ones((1, n))
    g[0, 0] = 0.0
    taus = np.concatenate([[1.0], tau])[None, :].copy()
    out = np.empty((t.size, n))
    if not kernel.qlv_run(t, x, np.ones(n), np.full(n, b), g_inf, g, taus, out):
        raise ParameterError("B", f"the elastic response overflows at B = {b:g} 1/m")
    return out[curve.at]


def wiechert_unit_responses(curve: FitCurve, kappa: float, tau: np.ndarray) -> np.ndarray:
    """``(samples, N)``: the force of one branch with ``k = 1`` N/m, ``b = tau_j`` N s/m and
    exponent ``kappa`` [1/m] for each ``tau`` [s], under ``curve``'s simulated history (the
    compiled engine, one element per branch), at its fitted samples."""
    n = tau.size
    net = Network(
        k0=np.zeros(n),
        kappa0=np.zeros(n),
        b0=np.zeros(n),
        k=np.ones((1, n)),
        kappa=np.full((1, n), kappa),
        b=np.asarray(tau, dtype=float)[None, :].copy(),
        delta=np.zeros(n),
    )
    x = np.repeat(curve.x_sim[:, None], n, axis=1)
    out = simulate_batch_or_nan(net, curve.t_sim, x)
    if not np.all(np.isfinite(out)):
        raise ParameterError("kappa", f"a branch force overflows at kappa = {kappa:g} 1/m")
    return out[curve.at]


def penalised_nnls(m: np.ndarray, f: np.ndarray, p: np.ndarray, floor: float = 0.0):
    """``argmin |m c - f|^2 + |p c|^2`` over ``c >= 0``; ``c[0]`` (the equilibrium) at
    least ``floor`` of ``sum c`` (raised to it when below: :data:`G_INF_FLOOR` for QLV)."""
    a = np.vstack([m, p]) if p.size else m
    rhs = np.concatenate([f, np.zeros(p.shape[0])])
    scale = np.linalg.norm(a, axis=0)
    scale[scale == 0] = 1.0
    c = nnls(a / scale, rhs, maxiter=50 * a.shape[1])[0] / scale
    rest = float(np.sum(c[1:]))
    if floor > 0 and c[0] < floor * (c[0] + rest):
        c[0] = floor / (1.0 - floor) * rest
    return c


def hat_trace(m: np.ndarray, p: np.ndarray, active: np.ndarray) -> float:
    """``tr(H)``, ``H = m_S (m_S^T m_S + p_S^T p_S)^-1 m_S^T`` on the active columns ``S``: the
    effective number of weights."""
    ms, ps = m[:, active], p[:, active]
    if not ms.shape[1]:
        return 0.0
    gram = ms.T @ ms
    return float(np.trace(np.linalg.pinv(gram + ps.T @ ps, hermitian=True) @ gram))


def fit_spectrum(
    curves: list[FitCurve],
    weighting: str = "peak",
    lambdas: np.ndarray | None = None,
    model: type = SpectrumQLV,
) -> FitResult:
    """Fit a regularised spectrum ``model`` to ``curves`` (module docstring): ``lam`` by
    leave-one-curve-out (one curve: generalised cross-validation) over ``lambdas``
    (default :data:`LAMBDAS`; a single value is taken as it is)."""
    if not curves:
        raise ParameterError("curve", "give at least one curve to fit")
    t0 = time.perf_counter()
    prob = SpectrumProblem(curves, weighting, model)
    grid = LAMBDAS if lambdas is None else np.asarray(lambdas, dtype=float)
    if grid.size == 0 or not np.all(grid >= 0):
        raise ParameterError("lambda", "give one or more smoothness penalties >= 0")
    everything = list(range(len(curves)))
    if grid.size == 1:
        scores, method = [math.nan], "given"
    elif len(curves) > 1:
        scores = [float(np.mean([prob.left_out_cost(lam, i) for i in everything])) for lam in grid]
        method = "leave-one-curve-out"
    else:
        scores = [prob.gcv(lam) for lam in grid]
        method = "generalised cross-validation"
    best = min(range(grid.size), key=lambda k: (scores[k], -grid[k]))
    lam = float(grid[best])
    theta, c = prob.fit_exponents(lam, everything, refine=True)
    fitted = prob.family.build(theta, c)
    result = _result(prob, fitted, theta, c, lam, time.perf_counter() - t0)
    result.regularisation = {
        "lambda": lam,
        "lambda_chosen_by": method,
        "lambdas": grid.tolist(),
        "cross_validation_cost": scores,
        "effective_parameters": result.regularisation["effective_parameters"],
        "active_weights": int(np.count_nonzero(c[1:])),
        "relaxation_times_s": prob.tau.tolist(),
    }
    return result


def _result(prob: SpectrumProblem, model, theta, c: np.ndarray, lam: float, wall: float):
    curves = prob.curves
    everything = list(range(len(curves)))
    cols = [prob.columns(j, theta) for j in everything]
    forces = [m @ c for m in cols]
    names = tuple(model.as_dict())
    nowhere = np.zeros(len(names))  # the Objective weighs forces only: no log-parameters
    obj = Objective(Space(type(model), names, nowhere, nowhere, nowhere), curves, prob.weighting)
    wres = np.concatenate([obj.weigh(j, f) for j, f in zip(everything, forces, strict=True)])
    w = np.concatenate(prob.w)
    m = np.vstack(cols) * w[:, None]
    penalty = math.sqrt(lam) * prob.p_scale * prob.d
    p_eff = len(theta) + hat_trace(m, penalty, c > 0)
    aic, bic = information_criteria(curves, forces, p_eff)
    # the elastic law: Gauss-Newton with the spectrum's shape held (d F / d ln p)
    values, jac = prob.family.law_columns(theta, c)
    law = [n for n, v in values.items() if v > 0]  # a weight of 0 has no ln p
    jac = jac[:, [list(values).index(n) for n in law]] * w[:, None]
    rel_se, corr, flat = gauss_newton(jac, wres)
    rel = dict(zip(law, rel_se.tolist(), strict=True))
    per_curve = [curve_errors(cv, f) for cv, f in zip(curves, forces, strict=True)]
    undet = undetermined(law, rel_se, flat)
    weight_names = [n for n in names if n not in values and not n.startswith("tau")]
    at_bounds = [n for n, v in zip(weight_names, c[1:], strict=True) if v == 0]
    at_bounds += [n for n in values if values[n] == 0]
    for name, v in zip(prob.family.exponents, theta, strict=True):
        if min(abs(math.log(v) - u) for u in (prob.fine[0], prob.fine[-1])) < 1e-3:
            at_bounds.insert(0, name)
    return FitResult(
        model=model,
        optimizer="nnls",
        cost="wls",
        curves=per_curve,
        rmse_sum_N=float(sum(cf.rmse_N for cf in per_curve)),
        wls=float(wres @ wres),
        aic=aic,
        bic=bic,
        std_errors={n: values[n] * rel[n] for n in law},
        rel_std_errors=rel,
        correlations=np.round(corr, 6).tolist(),
        undetermined=undet,
        hints=pinning.hints(undet, model.as_dict(), curves),
        at_bounds=at_bounds,
        evaluations=prob.evaluations,
        wall_time_s=wall,
        starts=1,
        discretisation_error=discretisation_error(model, curves, forces),
        forces=forces,
        weighting=prob.weighting,
        jacobian="none",
        regularisation={"effective_parameters": p_eff},
    )
