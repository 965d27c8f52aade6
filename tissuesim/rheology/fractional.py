"""Fractional (spring-pot) Wiechert elements, with bounded memory on the parallel network.

A spring-pot (Scott-Blair element) ``F = c D^alpha x``, ``0 < alpha < 1``,
relaxes as a power of time:

.. math::

    G_{sp}(t) = c\\, \\frac{t^{-\\alpha}}{\\Gamma(1 - \\alpha)}
             = c\\, \\frac{\\sin \\pi\\alpha}{\\pi} \\int_{-\\infty}^{\\infty}
               e^{\\alpha u} e^{-e^{u} t}\\, du

(Scott Blair's element; the second form is Euler's integral of the Gamma function with
``Gamma(alpha) Gamma(1 - alpha) = pi / sin(pi alpha)``; ``u`` is the log of a
relaxation rate). It is approximated by a sum of exponentials, Maxwell branches, and a
damper:

- the trapezoidal rule in ``u`` with :data:`PER_DECADE` nodes per decade of relaxation
  time over :data:`TAU_RANGE`, 1 ms to 100 s (9 nodes, weights ``c sin(pi alpha)/pi h
  e^(alpha u_j)``, at fixed times);
- the slow tail beyond half a step past the slowest node (rates below ``r_0``) by the
  2-point Gauss rule of ``int_0^r_0 r^(alpha - 1) e^(-r t) dr`` (Gauss-Jacobi: exact
  while ``e^(-r t)`` is a cubic in ``r``, its times ``1/(r_0 y_i)`` depend on
  ``alpha``): 2 branches;
- the fast tail beyond half a step past the fastest node (relaxation times below
  0.49 ms, shorter than the 1 ms step) as the damper ``b_0`` with its damping
  ``int k tau`` (a Maxwell branch far faster than the step is its damper: the branch
  this replaces relaxed in 0.05-0.5 ms);
- then the refinement: the relative changes of those 12 weights that minimise the
  squared relative errors of the relaxation over :data:`VALID_WINDOW` (121 times) and of
  its integral from 1 ms to 100 s (151 times: a ramp's end is felt from the next step),
  with a ridge penalty (:data:`_REFINE_RIDGE`) that keeps them near the closed form
  (changes of -6 % to +8 %, every weight positive for ``alpha`` in 0.001-0.999). It takes
  out the tails' errors (unrefined, the relaxation is within 2.2 % and its integral within
  0.5 %); what is left is mostly the rule's ripple (:data:`PER_DECADE`).

The weights follow from ``c`` (linearly) and ``alpha``: 11 branches and a damper, two
free parameters. (It replaces the trapezoidal rule at 2 per decade over 1 ms-1000 s with
one branch per tail: 15 branches, unrefined.)

Error of the approximation (measured against the closed forms above, over
``alpha`` in 0.05-0.95, :mod:`tests.test_fractional`): for ``t`` in
:data:`VALID_WINDOW` (1e-2 to 1e2 s), the relaxation ``G_sp(t)`` within 1.1 % (1.05 %,
the ripple at ``alpha = 0.95``; 0.32 % up to 0.5) and the ramp response
``c t^(1 - alpha) / Gamma(2 - alpha)`` (force per unit rate) within 0.08 % (the 15
branches: 1.02 % and 0.49 %); the compiled engine's ramp-and-hold (1 ms steps, ramps of
0.1-10 s, held 30 s) against the exact response of spring and spring-pot within 0.03 %
of peak at ``alpha = 0.1``, 0.08 % at 0.5 and 0.06 % at 0.9 (the 15 branches: 0.05 %,
0.39 % and 1.5 %, the last after a 0.1 s ramp, where the hold's first 10 ms leave the
window). The memory is bounded: beyond the slow tail's times (1e3 to 2e4 s, by ``alpha``)
the element relaxes to an exponential; below 1 ms it is a damper. Cost: 11 branches
against the nonlinear Wiechert's 2 (docs/fitting.md: the 32 x 32 tissue's step).

Models (parameters SI; ``c`` [N/m] is the spring-pot's coefficient with time in
seconds, i.e. ``c`` [N s^alpha / m] written at the reference time 1 s):

- ``fractional-wiechert``: a spring ``k0`` parallel to a spring-pot ``(c, alpha)``,
  linear (the fractional Kelvin-Voigt / Zener family's simplest member);
- ``nonlinear-fractional-wiechert``: the thesis's exponential springs (Eqs. 4.9,
  4.14-4.16) on the equilibrium spring (``k0, kappa0``) and on every branch of
  the spring-pot (one ``kappa``): ``k0, kappa0, c, alpha, kappa``.

Both map onto :class:`~tissuesim.rheology.network.Network` (11 branches and ``b0``), so the
compiled engine, its sensitivities, the fit and the distributed tissue run them
unchanged.
"""

import functools
import math
from dataclasses import dataclass

import numpy as np

from tissuesim.errors import ParameterError
from tissuesim.rheology.base import ModelParams
from tissuesim.rheology.network import Network

TAU_RANGE = (1e-3, 1e2)
"""Relaxation times [s] of the fastest and the slowest trapezoid node."""

PER_DECADE = 1.6
"""Nodes per decade of relaxation time (9 nodes over :data:`TAU_RANGE`). The rule's ripple in
the relaxation, ``2 |Gamma(alpha + 2 pi i / h)| / Gamma(alpha)`` for the step ``h`` in
``u``: 0.99 % at ``alpha = 0.95``, 0.30 % at 0.5, 0.13 % at 0.3."""

VALID_WINDOW = (1e-2, 1e2)
"""Times [s] over which the error bounds of the module docstring hold."""

_REFINE_T = (np.geomspace(*VALID_WINDOW, 121), np.geomspace(1e-3, VALID_WINDOW[1], 151))
"""Where the refinement compares the relaxation and its integral with the exact ones: the
window, and for the integral down to the 1 ms step (a ramp's end is felt from there)."""

_REFINE_RIDGE = 1e-2
"""Weight of the refinement's penalty on the relative changes of the rule's weights."""


def _gauss_jacobi_2(alpha: float) -> tuple[np.ndarray, np.ndarray]:
    """The 2-point Gauss rule of ``int_0^1 y^(alpha - 1) f(y) dy``: nodes and weights
    (exact for cubics; from the moments ``1 / (alpha + m)``)."""
    m0, m1, m2, m3 = (1.0 / (alpha + m) for m in range(4))
    # the monic orthogonal quadratic y^2 + a y + b: orthogonal to 1 and y
    a, b = np.linalg.solve([[m1, m0], [m2, m1]], [-m2, -m3])
    root = math.sqrt(a * a - 4.0 * b)
    y = np.array([(-a - root) / 2.0, (-a + root) / 2.0])
    w1 = (m1 - y[0] * m0) / (y[1] - y[0])
    return y, np.array([m0 - w1, w1])


def _rule(alpha: float) -> tuple[np.ndarray, np.ndarray, float]:
    """The closed-form rule for ``c = 1`` (module docstring): stiffnesses, times, damper."""
    lo, hi = TAU_RANGE
    n = round(math.log10(hi / lo) * PER_DECADE) + 1
    u = np.linspace(-math.log(hi), -math.log(lo), n)  # log relaxation rates [ln(1/s)]
    h = u[1] - u[0]
    s = math.sin(math.pi * alpha) / math.pi
    r_slow, r_fast = math.exp(u[0] - h / 2), math.exp(u[-1] + h / 2)  # where the tails start
    y, wy = _gauss_jacobi_2(alpha)
    k = np.concatenate([s * r_slow**alpha * wy, s * h * np.exp(alpha * u)])
    tau = np.concatenate([1.0 / (r_slow * y), np.exp(-u)])
    return k, tau, s * r_fast ** (alpha - 1) / (1 - alpha)


@functools.lru_cache(maxsize=1024)  # a fit asks for one order many times
def _unit_springpot(alpha: float) -> tuple[tuple[float, ...], tuple[float, ...], float]:
    """:func:`_rule` refined, for ``c = 1``: the relative changes ``e`` of its weights
    (stiffnesses and damper) that minimise the squared relative errors of the relaxation
    over the window and of its integral from 1 ms, plus ``_REFINE_RIDGE |e|^2``."""
    k, tau, b0 = _rule(alpha)
    t_g, t_i = _REFINE_T
    exact_g = t_g**-alpha / math.gamma(1 - alpha)
    exact_i = t_i ** (1 - alpha) / math.gamma(2 - alpha)
    g = np.exp(-t_g[:, None] / tau) / exact_g[:, None]  # per unit weight, relative
    i = tau * -np.expm1(-t_i[:, None] / tau) / exact_i[:, None]
    cols = np.block([[g, np.zeros((t_g.size, 1))], [i, 1.0 / exact_i[:, None]]])
    w = np.append(k, b0)
    lhs = np.vstack([cols * w, math.sqrt(_REFINE_RIDGE) * np.eye(w.size)])
    rhs = np.concatenate([1.0 - cols @ w, np.zeros(w.size)])
    w = w * (1.0 + np.linalg.lstsq(lhs, rhs, rcond=None)[0])
    return tuple(w[:-1]), tuple(tau), float(w[-1])


def springpot_prony(c: float, alpha: float) -> tuple[np.ndarray, np.ndarray, float]:
    """Branch stiffnesses [N/m], relaxation times [s] and the parallel damper [N s/m] of the
    spring-pot ``(c, alpha)``.

    ``sum_j k_j exp(-t / tau_j)`` approximates ``c t^-alpha / Gamma(1 - alpha)``, and
    ``b0 + sum_j k_j tau_j (1 - exp(-t / tau_j))`` its integral (module docstring: the
    rule, its tails, the refinement and the error).
    """
    if not 0.0 < alpha < 1.0:
        raise ParameterError("alpha", f"the spring-pot's order must be in (0, 1), got {alpha}")
    k, tau, b0 = _unit_springpot(float(alpha))
    return c * np.array(k), np.array(tau), c * b0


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
        "springs (11 Maxwell branches and a damper)"
    )
    positive = ("k0", "c", "alpha")
    nonnegative = ("kappa0", "kappa")

    def network(self) -> Network:
        k, tau, b0 = springpot_prony(self.c, self.alpha)
        return Network.single(
            k0=self.k0,
            kappa0=self.kappa0,
            b0=b0,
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
    description = "spring k0 parallel to a spring-pot c D^alpha (11 Maxwell branches, a damper)"
    positive = ("k0", "c", "alpha")

    def network(self) -> Network:
        nonlinear = NonlinearFractionalWiechert(self.k0, 0.0, self.c, self.alpha, 0.0)
        return nonlinear.network()
