"""The fitted parameters of a model: names, log-space bounds and a heuristic start.

Parameters are fitted in log space, ``theta = ln p``, which keeps them positive
and makes the optimiser's steps relative.
"""

import re
from dataclasses import dataclass

import numpy as np

from tissuesim.errors import ParameterError
from tissuesim.fit.curves import FitCurve
from tissuesim.rheology import MODELS, ModelParams, Network


def fit_order() -> tuple[str, ...]:
    """Every registered model, simplest first: by the number of fitted parameters
    (:attr:`ModelParams.complexity`), ties in registry order."""
    return tuple(sorted(MODELS, key=lambda name: MODELS[name].complexity()))


@dataclass(frozen=True)
class Space:
    """The fitted parameters of one model: names, log-space bounds and start.

    Bounds come from the data's scales: a stiffness ``K = peak force / peak
    depth`` [N/m], the shortest sampling interval and the longest duration
    [s] for relaxation times, and the peak depth for exponents and the
    engagement depth.
    """

    model: type[ModelParams]
    names: tuple[str, ...]
    lower: np.ndarray
    upper: np.ndarray
    start: np.ndarray

    @property
    def size(self) -> int:
        return len(self.names)

    def params(self, theta: np.ndarray) -> ModelParams:
        values = dict(zip(self.names, np.exp(theta).tolist(), strict=True))
        return self.model.from_dict(values)

    def params_list(self, thetas: np.ndarray) -> tuple[list[ModelParams], np.ndarray]:
        """The parameter set of every valid row of ``thetas``, and the mask of valid rows.

        Some models restrict their parameters beyond positivity (e.g. a
        Maxwell-Kelvin set must have a positive relaxation spectrum, a QLV set
        fractions that sum below 1): rows that break such a rule are left out.
        """
        out, valid = [], []
        for th in np.atleast_2d(thetas):
            try:
                p = self.params(th)
                if self.model.uses_network:
                    p.network()  # the network's own checks (e.g. Maxwell-Kelvin)
                out.append(p)
                valid.append(True)
            except ParameterError:
                valid.append(False)
        return out, np.array(valid, dtype=bool)

    def network(self, thetas: np.ndarray) -> tuple[Network | None, np.ndarray]:
        """One element per valid row of ``thetas``, and the mask of valid rows."""
        params, valid = self.params_list(thetas)
        nets = [p.network() for p in params]
        return (Network.concat(nets) if nets else None), valid

    def clip(self, theta: np.ndarray) -> np.ndarray:
        return np.clip(theta, self.lower, self.upper)


def make_space(
    model: type[ModelParams], curves: list[FitCurve], branches: int | None = None
) -> Space:
    """Bounds and a heuristic start for ``model`` from the scales of ``curves``.

    ``branches``: relaxation branches of a model whose number of branches is free
    (default: the model's :attr:`ModelParams.default_branches`).
    """
    names = model.parameter_names(branches)
    peak_x = max(float(np.max(np.abs(c.x_sim))) for c in curves)
    peak_f = max(c.peak for c in curves)
    stiff = peak_f / peak_x
    t_min = min(float(np.min(np.diff(c.t))) if c.samples > 1 else 1.0 for c in curves)
    t_max = max(float(c.t[-1] - c.t[0]) for c in curves)
    springs = [n for n in names if _kind(n) == "k"]  # c, a spring-pot's, counts as one
    timed = sorted((n for n in names if _kind(n) in ("b", "tau")), key=_index)
    fractions = [n for n in names if _kind(n) == "g"]
    taus = np.geomspace(max(3 * t_min, t_max / 300), t_max / 3, max(len(timed), 1))
    lo, hi, start = [], [], []
    for n in names:
        kind = _kind(n)
        if kind == "k":
            lo.append(stiff * 1e-5), hi.append(stiff * 1e3), start.append(stiff / len(springs))
        elif kind == "b":
            partner = "k" + n[1:] if "k" + n[1:] in names else "k"
            k_guess = stiff / len(springs) if partner in names else stiff
            lo.append(stiff * 1e-5 * t_min * 1e-2)
            hi.append(stiff * 1e3 * t_max * 1e2)
            start.append(k_guess * taus[timed.index(n)])
        elif kind == "tau":
            lo.append(t_min * 1e-2), hi.append(t_max * 1e2), start.append(taus[timed.index(n)])
        elif kind in ("kappa", "B"):
            lo.append(1e-3 / peak_x), hi.append(30.0 / peak_x), start.append(1.0 / peak_x)
        elif kind == "A":  # A (e^(B x) - 1) = peak force at the start B = 1 / peak depth
            lo.append(peak_f * 1e-5), hi.append(peak_f * 1e5), start.append(peak_f / (np.e - 1))
        elif kind == "alpha":  # spring-pot order, in (0, 1)
            lo.append(1e-3), hi.append(0.99), start.append(0.3)
        elif kind == "C":  # Fung's spectrum height, dimensionless
            lo.append(1e-4), hi.append(1e3), start.append(0.1)
        elif kind == "g":  # fractions of the relaxation function, summing below 1
            lo.append(1e-6), hi.append(1.0), start.append(0.5 / len(fractions))
        else:  # delta
            lo.append(1e-4 * peak_x), hi.append(0.9 * peak_x), start.append(0.3 * peak_x)
    lower, upper = np.log(lo), np.log(hi)
    return Space(model, names, lower, upper, np.clip(np.log(start), lower, upper))


def _index(name: str) -> int:
    m = re.search(r"[0-9]+$", name)
    return int(m.group()) if m else 0


def _kind(name: str) -> str:
    if name.startswith("kappa"):
        return "kappa"
    if name in ("delta", "A", "B", "alpha", "C"):
        return name
    if name == "c":  # a spring-pot's coefficient at 1 s: a stiffness's scales
        return "k"
    m = re.fullmatch(r"([kb]|g|tau)[0-9]*", name)
    if m:
        return m.group(1)
    raise ParameterError(name, "no fitting bounds are defined for this parameter")
