"""Maxwell element: spring k in series with damper b (thesis Eq. 1.7)."""

from dataclasses import dataclass

import numpy as np

from tissuesim.rheology.base import LinearModel, Prony


@dataclass(frozen=True)
class Maxwell(LinearModel):
    """``F(s)/U(s) = k b s / (b s + k)`` (Eq. 1.7); no residual force.

    Attributes:
        k: stiffness [N/m].
        b: damping [N s/m].
    """

    k: float
    b: float

    name = "maxwell"
    description = "spring in series with damper (Eq. 1.7)"
    positive = ("k", "b")

    def transfer_function(self) -> tuple[np.ndarray, np.ndarray]:
        return np.array([self.k * self.b, 0.0]), np.array([self.b, self.k])

    def prony(self) -> Prony:
        return Prony(k_inf=0.0, b0=0.0, k=(self.k,), tau=(self.b / self.k,))
