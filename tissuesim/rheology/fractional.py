"""Fractional (spring-pot) Wiechert elements, with bounded memory on the parallel network.

A spring-pot (Scott-Blair element) ``F = c D^alpha x``, ``0 < alpha < 1``,
relaxes as a power of time:

.. math::

    G_{sp}(t) = c\\, \\frac{t^{-\\alpha}}{\\Gamma(1 - \\alpha)}
             = c\\, \\frac{\\sin \\pi\\alpha}{\\pi} \\int_{-\\infty}^{\\infty}
               e^{\\alpha u} e^{-e^{u} t}\\, du

(Scott Blair's element; the second form is Euler's integral of the Gamma function with
``Gamma(alpha) Gamma(1 - alpha) = pi / sin(pi alpha)``; ``u`` is the log of a
relaxation rate). It is approximated by a sum of exponentials, a fixed set of
Maxwell branches: the trapezoidal rule in ``u`` with :data:`PER_DECADE` nodes per
decade of relaxation time over :data:`TAU_RANGE` (weights ``c sin(pi alpha)/pi h
e^(alpha u_j)``, halved at the two ends), plus one branch for each tail beyond the
nodes: the slow tail (weight ``c sin(pi alpha)/pi e^(alpha u_0) / alpha``) at its
mean rate ``alpha / (1 + alpha) e^(u_0)``, and the fast tail with the damping
``sum k tau`` and second moment ``sum k tau^2`` of the exact tail. The relaxation
times are fixed, the weights follow from ``c`` and ``alpha``: 15 branches, two
free parameters.

Error of the approximation (measured against the closed forms above, over
``alpha`` in 0.05-0.95, :mod:`tests.test_fractional`): for ``t`` in
:data:`VALID_WINDOW` (1e-2 to 1e2 s), the relaxation ``G_sp(t)`` within 1.1 % and
the ramp response ``c t^(1 - alpha) / Gamma(2 - alpha)`` (force per unit rate)
within 0.5 %; the compiled engine's ramp-and-hold (1 ms steps, ramps of 0.1-10 s,
held 30 s) against the exact response of spring and spring-pot within 0.05 % of
peak at ``alpha = 0.1`` and 0.39 % at 0.5 (1.5 % at 0.9 after a 0.1 s ramp, where
the hold's first 10 ms leave the window). The memory is bounded: beyond 1e3 s the
element relaxes to an exponential; below 1e-3 s it is a damper. Cost: 15 branches
against the nonlinear Wiechert's 2; in the tissue grid, with today's kernel, also the
node-by-node path: the branches of 1-30 ms take ``phi1`` beyond the vectorised fast
pass's series range at 1 ms steps (docs/fitting.md: 530 against 27 us per 1024-node
step).

Models (parameters SI; ``c`` [N/m] is the spring-pot's coefficient with time in
seconds, i.e. ``c`` [N s^alpha / m] written at the reference time 1 s):

- ``fractional-wiechert``: a spring ``k0`` parallel to a spring-pot ``(c, alpha)``,
  linear (the fractional Kelvin-Voigt / Zener family's simplest member);
- ``nonlinear-fractional-wiechert``: the thesis's exponential springs (Eqs. 4.9,
  4.14-4.16) on the equilibrium spring (``k0, kappa0``) and on every branch of
  the spring-pot (one ``kappa``): ``k0, kappa0, c, alpha, kappa``.

Both map onto :class:`~tissuesim.rheology.network.Network` (15 branches), so the
compiled engine, its sensitivities, the fit and the distributed tissue run them
unchanged.
"""

import math
from dataclasses import dataclass

import numpy as np

from tissuesim.errors import ParameterError
from tissuesim.rheology.base import ModelParams
from tissuesim.rheology.network import Network

TAU_RANGE = (1e-3, 1e3)
"""Relaxation times [s] of the first and last trapezoid node."""

PER_DECADE = 2
"""Nodes per decade of relaxation time (the rule's ripple is below 1e-3 at 2; the
window's ends dominate the error)."""

VALID_WINDOW = (1e-2, 1e2)
"""Times [s] over which the error bounds of the module docstring hold."""


def springpot_prony(c: float, alpha: float) -> tuple[np.ndarray, np.ndarray]:
    """Branch stiffnesses [N/m] and relaxation times [s] of the spring-pot ``(c, alpha)``.

    ``sum_j k_j exp(-t / tau_j)`` approximates ``c t^-alpha / Gamma(1 - alpha)``
    (module docstring: the rule, its tails and its error).
    """
    if not 0.0 < alpha < 1.0:
        raise ParameterError("alpha", f"the spring-pot's order must be in (0, 1), got {alpha}")
    lo, hi = TAU_RANGE
    n = round(math.log10(hi / lo) * PER_DECADE) + 1
    u = np.linspace(-math.log(hi), -math.log(lo), n)  # log relaxation rates [ln(1/s)]
    h = u[1] - u[0]
    s = c * math.sin(math.pi * alpha) / math.pi
    w = s * h * np.exp(alpha * u)
    w[[0, -1]] *= 0.5
    u0, u1 = u[0], u[-1]
    slow_k = s * math.exp(alpha * u0) / alpha
    slow_tau = (1 + alpha) / alpha * math.exp(-u0)
    fast_b = s * math.exp((alpha - 1) * u1) / (1 - alpha)  # sum k tau of the fast tail
    fast_tau = math.exp(-u1) * (1 - alpha) / (2 - alpha)  # its sum k tau^2 / sum k tau
    k = np.concatenate([[slow_k], w, [fast_b / fast_tau]])
    tau = np.concatenate([[slow_tau], np.exp(-u), [fast_tau]])
    return k, tau


def springpot_relaxation(c: float, alpha: float, t: np.ndarray) -> np.ndarray:
    """The exact spring-pot relaxation ``c t^-alpha / Gamma(1 - alpha)`` [N/m] at ``t`` [s]."""
    return c * np.asarray(t, dtype=float) ** -alpha / math.gamma(1 - alpha)


class _SpringPot:
    """What the two spring-pot models share: the order below 1, and the stiffnesses
    that scale with the area (``k0`` and ``c``; Eqs. 4.9-4.10)."""

    def __post_init__(self) -> None:
        super().__post_init__()
        if not self.alpha < 1.0:
            raise ParameterError("alpha", f"must be < 1, got {self.alpha}")

    @classmethod
    def area_scaled_fields(cls) -> tuple[str, ...]:
        return ("k0", "c")


@dataclass(frozen=True)
class NonlinearFractionalWiechert(_SpringPot, ModelParams):
    """Attributes:
    k0: equilibrium spring coefficient [N/m], > 0.
    kappa0: its exponent [1/m], >= 0.
    c: spring-pot coefficient [N/m] (time in s: [N s^alpha / m]), > 0.
    alpha: spring-pot order, 0 < alpha < 1 (0: a spring, 1: a damper).
    kappa: exponent of every spring-pot branch's spring [1/m], >= 0.
    """

    k0: float
    kappa0: float
    c: float
    alpha: float
    kappa: float

    name = "nonlinear-fractional-wiechert"
    description = (
        "exponential spring parallel to a spring-pot c D^alpha with exponential branch "
        "springs (15 fixed Maxwell branches)"
    )
    positive = ("k0", "c", "alpha")
    nonnegative = ("kappa0", "kappa")

    def network(self) -> Network:
        k, tau = springpot_prony(self.c, self.alpha)
        return Network.single(
            k0=self.k0,
            kappa0=self.kappa0,
            k=tuple(k),
            kappa=(self.kappa,) * k.size,
            b=tuple(k * tau),
        )


@dataclass(frozen=True)
class FractionalWiechert(_SpringPot, ModelParams):
    """Attributes:
    k0: equilibrium stiffness [N/m], > 0.
    c: spring-pot coefficient [N/m] (time in s: [N s^alpha / m]), > 0.
    alpha: spring-pot order, 0 < alpha < 1.
    """

    k0: float
    c: float
    alpha: float

    name = "fractional-wiechert"
    description = "spring k0 parallel to a spring-pot c D^alpha (15 fixed Maxwell branches)"
    positive = ("k0", "c", "alpha")

    def network(self) -> Network:
        nonlinear = NonlinearFractionalWiechert(self.k0, 0.0, self.c, self.alpha, 0.0)
        return nonlinear.network()
