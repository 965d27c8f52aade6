"""Kelvin-Voigt element: spring k parallel to damper b (thesis Eq. 1.5-1.6)."""

from dataclasses import dataclass

import numpy as np

from tissuesim.rheology.base import LinearModel, Prony


@dataclass(frozen=True)
class KelvinVoigt(LinearModel):
    """``F = k u + b du/dt``; ``F(s)/U(s) = b s + k`` (Eq. 1.6).

    An ideal step needs an infinite force (the damper's impulse); the
    simulator reports the force without that impulse.

    Attributes:
        k: stiffness [N/m].
        b: damping [N s/m].
    """

    k: float
    b: float

    name = "kelvin-voigt"
    description = "spring parallel to damper (Eq. 1.6)"
    positive = ("k", "b")

    def transfer_function(self) -> tuple[np.ndarray, np.ndarray]:
        return np.array([self.b, self.k]), np.array([1.0])

    def prony(self) -> Prony:
        return Prony(k_inf=self.k, b0=self.b, k=(), tau=())
