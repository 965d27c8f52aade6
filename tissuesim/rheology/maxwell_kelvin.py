"""Maxwell-Kelvin element: a Kelvin element (k0 parallel to Maxwell(k1, b1))
in series with a Maxwell element (k2, b2) (thesis Eq. 1.10, Fig. 1.4a).

The thesis gives Eq. 1.10 only as "second order over second order" with
coefficients that are "linear combinations of the parameters" (the raw text is
garbled there); the coefficients below are derived here from the series
connection ``1/G = 1/G_Kelvin + 1/G_Maxwell`` and checked in the tests against
a direct simulation of the five-element network.
"""

from dataclasses import dataclass

import numpy as np

from tissuesim.errors import ParameterError
from tissuesim.rheology.base import LinearModel, Prony


@dataclass(frozen=True)
class MaxwellKelvin(LinearModel):
    """Five elements; the force relaxes to zero under constant depth.

    .. math::

        \\frac{F}{U} = \\frac{b_1 b_2 k_2 (k_0 + k_1) s^2 + k_0 k_1 k_2 b_2 s}
        {b_1 b_2 (k_0 + k_1 + k_2) s^2 + (b_1 k_2 (k_0 + k_1) + b_2 k_1 (k_0 + k_2)) s
        + k_0 k_1 k_2}

    Attributes:
        k0: Kelvin parallel stiffness [N/m].
        k1: Kelvin branch stiffness [N/m].
        b1: Kelvin branch damping [N s/m].
        k2: series Maxwell stiffness [N/m].
        b2: series Maxwell damping [N s/m].
    """

    k0: float
    k1: float
    b1: float
    k2: float
    b2: float

    name = "maxwell-kelvin"
    description = "Kelvin(k0, k1, b1) in series with Maxwell(k2, b2) (Eq. 1.10)"
    positive = ("k0", "k1", "b1", "k2", "b2")

    def transfer_function(self) -> tuple[np.ndarray, np.ndarray]:
        k0, k1, b1, k2, b2 = self.k0, self.k1, self.b1, self.k2, self.b2
        num = np.array([b1 * b2 * k2 * (k0 + k1), k0 * k1 * k2 * b2, 0.0])
        den = np.array(
            [b1 * b2 * (k0 + k1 + k2), b1 * k2 * (k0 + k1) + b2 * k1 * (k0 + k2), k0 * k1 * k2]
        )
        return num, den

    def prony(self) -> Prony:
        """Exact equivalent two-branch Maxwell network (partial fractions of G(s)/s).

        Spring-damper networks have real, negative, simple poles and positive
        residues, so the equivalent generalized Maxwell model is physical.
        """
        num, den = self.transfer_function()
        a2, a1 = num[0], num[1]
        d2, d1, d0 = den
        disc = d1 * d1 - 4.0 * d2 * d0
        if not disc > 0:
            raise ParameterError("k0", "Maxwell-Kelvin poles are not distinct and real")
        root = np.sqrt(disc)
        # p = -pole, ordered; written to avoid cancellation
        p_small = 2.0 * d0 / (d1 + root)
        p_large = (d1 + root) / (2.0 * d2)
        ks, taus = [], []
        for p_i, p_j in ((p_small, p_large), (p_large, p_small)):
            ks.append(float((a1 - a2 * p_i) / (d2 * (p_j - p_i))))
            taus.append(float(1.0 / p_i))
        if min(ks) <= 0:
            raise ParameterError("k0", "Maxwell-Kelvin relaxation spectrum is not positive")
        return Prony(k_inf=0.0, b0=0.0, k=tuple(ks), tau=tuple(taus))
