"""QLV with the fractional-Zener (Mittag-Leffler) reduced relaxation function.

.. math::

    G(t) = 1 - g_1 + g_1\\, E_\\alpha\\!\\left(-(t/\\tau_1)^\\alpha\\right),
    \\qquad \\sigma_e(x) = A\\,(e^{B x} - 1)

(Fung's QLV, Biomechanics, 2nd ed., Springer 1993, section 7.6, with the relaxation
of a spring in series with a spring-pot, parallel to a spring: the fractional Zener
or standard linear solid, Bagley & Torvik, J. Rheol. 27, 1983; Mainardi,
*Fractional Calculus and Waves in Linear Viscoelasticity*, Imperial College Press
2010, section 3.2). ``E_alpha`` is the Mittag-Leffler function: ``G`` is finite at
``t = 0`` (``G(0) = 1``), decays as ``(t/tau1)^-alpha`` for ``t >> tau1`` to the
equilibrium ``1 - g1``, and is the standard linear solid at ``alpha = 1``. Where the
spring-pot models (:mod:`tissuesim.rheology.fractional`) have an unbounded relaxation
at ``t -> 0``, this one has a bounded instantaneous modulus.

Its relaxation spectrum is the Cole-Cole distribution (Mainardi 2010, Eq. 3.59): per
unit ``v = ln(tau1 / tau)``,

.. math::

    w(v) = \\frac{\\sin \\pi\\alpha / \\pi}{2 \\cosh \\alpha v + 2 \\cos \\pi\\alpha},
    \\qquad \\int_{-\\infty}^{v} w = \\frac{\\arctan\\frac{e^{\\alpha v} +
    \\cos\\pi\\alpha}{\\sin\\pi\\alpha} - \\arctan\\cot\\pi\\alpha}{\\pi\\alpha}

(total 1). It is simulated as the Prony-series QLV
(:class:`~tissuesim.rheology.qlv.QuasiLinearViscoelastic`, its exact compiled step) on
fixed relaxation times, :data:`PER_DECADE` per decade over :data:`TAU_RANGE`: each
term carries the exact spectral mass of its cell in ``ln tau`` (the closed form above),
the two end cells extended to the tails, so ``G(0) = 1`` and ``G(inf) = 1 - g1`` are
exact; every parameter set has the same 25 terms.

Error in ``G`` (a fraction of ``G(0)``), ``t`` in :data:`VALID_WINDOW`, ``tau1`` from
3 ms to 30 s (tests/test_fractional_qlv.py): within 7.7e-4 at ``alpha = 1/2``
against the closed form ``E_1/2(-sqrt(x)) = erfcx(sqrt(x))``; against the spectral
integral by adaptive quadrature within 4e-4 for ``alpha`` up to 0.3, 2e-3 up to 0.7 and
5.9e-3 at 0.9 (the spectrum narrows towards the single exponential of ``alpha = 1``,
which one cell of 1/3 decade cannot place: the error grows towards it). A ramp of 0.5 s
to 3 mm and its hold, at 1 ms, against the convolution with the closed form by
quadrature: within 1.8e-3 of peak (the terms' error in the first 10 ms, where ``G`` is
steepest).

Parameters: ``A`` [N], ``B`` [1/m], ``g1`` (relaxing fraction, 0-1), ``alpha`` (0-1),
``tau1`` [s].
"""

import math
from dataclasses import dataclass

import numpy as np

from tissuesim.errors import ParameterError
from tissuesim.rheology.qlv import PronyQLV, QuasiLinearViscoelastic

TAU_RANGE = (1e-3, 1e5)
"""Relaxation times [s] of the first and last Prony term: the 1 ms step to well beyond
any hold (mass slower than 1e5 s is unrelaxed within 0.1 % after 100 s)."""

PER_DECADE = 3
"""Prony terms per decade of relaxation time."""

VALID_WINDOW = (1e-2, 1e2)
"""Times [s] over which the error bounds of the module docstring hold."""

_TAUS = np.geomspace(*TAU_RANGE, round(math.log10(TAU_RANGE[1] / TAU_RANGE[0]) * PER_DECADE) + 1)
_EDGES = np.concatenate([[0.0], np.sqrt(_TAUS[:-1] * _TAUS[1:]), [math.inf]])
"""Cell edges in relaxation time [s]: geometric midpoints, the end cells open."""


def cole_cole_cumulative(alpha: float, v: np.ndarray) -> np.ndarray:
    """Spectral mass of ``E_alpha(-(t/tau1)^alpha)`` with ``ln(tau1 / tau) < v`` (module
    docstring), ``0 < alpha < 1``; ``v`` may be infinite."""
    c, s = math.cos(math.pi * alpha), math.sin(math.pi * alpha)
    ev = np.exp(np.clip(alpha * np.asarray(v, dtype=float), -700.0, 700.0))
    return (np.arctan((ev + c) / s) - math.atan(c / s)) / (math.pi * alpha)


@dataclass(frozen=True)
class FractionalQLV(PronyQLV):
    """Attributes:
    A: force scale of the elastic response [N], > 0.
    B: its exponent [1/m], > 0.
    g1: relaxing fraction of the reduced relaxation function, 0 < g1 < 1.
    alpha: order of the spring-pot, 0 < alpha < 1.
    tau1: relaxation time of the Mittag-Leffler function [s], > 0.
    """

    A: float
    B: float
    g1: float
    alpha: float
    tau1: float

    name = "qlv-fractional"
    description = (
        "QLV: A (exp(B x) - 1) with the fractional-Zener relaxation "
        "1 - g1 + g1 E_alpha(-(t/tau1)^alpha) (25 fixed Prony terms)"
    )
    positive = ("A", "B", "g1", "alpha", "tau1")
    uses_network = False

    def __post_init__(self) -> None:
        super().__post_init__()
        if not self.g1 < 1.0:
            raise ParameterError("g1", f"the relaxing fraction must be below 1, got {self.g1}")
        if not self.alpha < 1.0:
            raise ParameterError("alpha", f"must be < 1, got {self.alpha}")

    @classmethod
    def area_scaled_fields(cls) -> tuple[str, ...]:
        return ("A",)

    def elastic_force_at(self, x: float) -> float:
        """The instantaneous elastic response ``sigma_e`` [N] at depth ``x`` [m]."""
        return self.A * math.expm1(self.B * x)

    def prony_terms(self) -> tuple[np.ndarray, np.ndarray]:
        """Fractions (dimensionless) and relaxation times [s] of the Prony terms: each
        term the exact spectral mass of its cell (module docstring)."""
        with np.errstate(divide="ignore"):  # the open ends: v = -inf, +inf
            v = np.log(self.tau1 / _EDGES)
        mass = -np.diff(cole_cole_cumulative(self.alpha, v))
        return self.g1 * mass, _TAUS.copy()

    def prony(self) -> QuasiLinearViscoelastic:
        g, tau = self.prony_terms()
        return QuasiLinearViscoelastic(A=self.A, B=self.B, g=tuple(g), tau=tuple(tau))
