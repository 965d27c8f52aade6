"""Fung's QLV with the continuous (box) relaxation spectrum.

.. math::

    G(t) = \\frac{1 + C\\,[E_1(t/\\tau_2) - E_1(t/\\tau_1)]}{1 + C \\ln(\\tau_2/\\tau_1)},
    \\qquad \\sigma_e(x) = A\\,(e^{B x} - 1)

(Fung, Biomechanics: Mechanical Properties of Living Tissues, 2nd ed.,
Springer 1993, section 7.6, the reduced relaxation function of a continuous
spectrum; ``E1`` the exponential integral). The spectrum is uniform in ``ln tau`` between
``tau1`` and ``tau2``: ``E1(t/tau2) - E1(t/tau1) = int_{ln tau1}^{ln tau2}
e^(-t/tau) d ln tau``. It is simulated as the Prony-series QLV
(:class:`~tissuesim.rheology.qlv.QuasiLinearViscoelastic`, its compiled exact
step) by the midpoint rule in ``ln tau`` with :data:`TERMS` terms, so that any
``tau1, tau2`` give the same number of terms (a batch shares them):
``g_i = C D / (1 + C L)``, ``L = ln(tau2 / tau1)``, ``D = L / TERMS``, ``tau_i``
at the midpoints. The fractions sum exactly to the continuous one's, so
``G(0) = 1`` and ``G(inf) = 1 / (1 + C L)`` are kept.

Error in ``G`` (a fraction of the instantaneous response), every ``t``: the
midpoint rule's bound ``C L / (1 + C L) D^2 max|f''| / 24`` with ``f(v) =
exp(-t e^-v)``, ``max|f''| < 0.31``, i.e. below ``0.013 D^2``; measured against
scipy's ``exp1`` (tests/test_qlv_fung.py): 1.1e-3 over 8 decades (``D = 1.15``),
4.6e-4 over 4 decades.

Parameters: ``A`` [N], ``B`` [1/m], ``C`` (dimensionless), ``tau1 < tau2`` [s].
"""

import math
from dataclasses import dataclass

import numpy as np

from tissuesim.errors import ParameterError
from tissuesim.rheology.qlv import PronyQLV, QuasiLinearViscoelastic

TERMS = 16
"""Prony terms of the midpoint rule (error above)."""


@dataclass(frozen=True)
class FungQLV(PronyQLV):
    """Attributes:
    A: force scale of the elastic response [N], > 0.
    B: its exponent [1/m], > 0.
    C: height of the box spectrum (dimensionless), > 0.
    tau1: shortest relaxation time of the spectrum [s], > 0.
    tau2: longest [s], > tau1.
    """

    A: float
    B: float
    C: float
    tau1: float
    tau2: float

    name = "qlv-fung"
    description = "Fung's QLV: A (exp(B x) - 1) with the box spectrum G(t) (C, tau1, tau2)"
    positive = ("A", "B", "C", "tau1", "tau2")
    uses_network = False

    def __post_init__(self) -> None:
        super().__post_init__()
        if not self.tau2 > self.tau1:
            raise ParameterError("tau2", f"must exceed tau1 ({self.tau1} s), got {self.tau2}")

    @classmethod
    def area_scaled_fields(cls) -> tuple[str, ...]:
        return ("A",)

    def elastic_force_at(self, x: float) -> float:
        """The instantaneous elastic response ``sigma_e`` [N] at depth ``x`` [m]."""
        return self.A * math.expm1(self.B * x)

    def relaxation(self, t: np.ndarray) -> np.ndarray:
        """The exact reduced relaxation function ``G(t)`` (dimensionless), ``t > 0`` [s]."""
        from scipy.special import exp1  # scipy's import costs 0.2 s: only when asked

        t = np.asarray(t, dtype=float)
        span = math.log(self.tau2 / self.tau1)
        return (1 + self.C * (exp1(t / self.tau2) - exp1(t / self.tau1))) / (1 + self.C * span)

    def prony(self) -> QuasiLinearViscoelastic:
        """The Prony-series QLV of the midpoint rule (module docstring)."""
        span = math.log(self.tau2 / self.tau1)
        step = span / TERMS
        g = self.C * step / (1 + self.C * span)
        tau = self.tau1 * np.exp(step * (np.arange(TERMS) + 0.5))
        return QuasiLinearViscoelastic(A=self.A, B=self.B, g=(g,) * TERMS, tau=tuple(tau))
