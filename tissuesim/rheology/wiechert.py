"""Linear Wiechert element: spring k0 parallel to two Maxwell branches
(k1, b1) and (k2, b2) (thesis Eq. 1.11, Fig. 1.4b)."""

from dataclasses import dataclass

import numpy as np

from tissuesim.rheology.base import LinearModel, Prony


@dataclass(frozen=True)
class Wiechert(LinearModel):
    """``F(s)/U(s) = (A2 s^2 + A1 s + A0) / (B2 s^2 + B1 s + B0)`` (Eq. 1.11).

    Attributes:
        k0: equilibrium stiffness [N/m].
        k1, k2: branch stiffnesses [N/m].
        b1, b2: branch dampings [N s/m].
    """

    k0: float
    k1: float
    k2: float
    b1: float
    b2: float

    name = "wiechert"
    description = "linear Wiechert: k0 parallel to Maxwell(k1, b1) and Maxwell(k2, b2) (Eq. 1.11)"
    positive = ("k1", "k2", "b1", "b2")
    nonnegative = ("k0",)

    def transfer_function(self) -> tuple[np.ndarray, np.ndarray]:
        k0, k1, k2, b1, b2 = self.k0, self.k1, self.k2, self.b1, self.b2
        # coefficients exactly as printed in Eq. 1.11
        a2 = b1 * b2 * (k0 + k1 + k2)
        a1 = b1 * k2 * (k0 + k1) + b2 * k1 * (k0 + k2)
        a0 = k0 * k1 * k2
        return np.array([a2, a1, a0]), np.array([b1 * b2, b1 * k2 + b2 * k1, k1 * k2])

    def prony(self) -> Prony:
        return Prony(
            k_inf=self.k0, b0=0.0, k=(self.k1, self.k2), tau=(self.b1 / self.k1, self.b2 / self.k2)
        )
