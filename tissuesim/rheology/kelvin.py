"""Kelvin element (standard linear solid): spring k0 parallel to a Maxwell
element (k1, b1) (thesis Eqs. 1.8-1.9)."""

from dataclasses import dataclass

import numpy as np

from tissuesim.rheology.base import LinearModel, Prony


@dataclass(frozen=True)
class Kelvin(LinearModel):
    """``F(s)/U(s) = (b1 (k0 + k1) s + k0 k1) / (b1 s + k1)`` (Eq. 1.9).

    Attributes:
        k0: parallel (equilibrium) stiffness [N/m].
        k1: Maxwell-branch stiffness [N/m].
        b1: Maxwell-branch damping [N s/m].
    """

    k0: float
    k1: float
    b1: float

    name = "kelvin"
    description = "standard linear solid: k0 parallel to Maxwell(k1, b1) (Eq. 1.9)"
    positive = ("k0", "k1", "b1")

    def transfer_function(self) -> tuple[np.ndarray, np.ndarray]:
        k0, k1, b1 = self.k0, self.k1, self.b1
        return np.array([b1 * (k0 + k1), k0 * k1]), np.array([b1, k1])

    def prony(self) -> Prony:
        return Prony(k_inf=self.k0, b0=0.0, k=(self.k1,), tau=(self.b1 / self.k1,))
