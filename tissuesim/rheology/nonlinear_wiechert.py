"""Nonlinear Wiechert element, 8 parameters (thesis Eqs. 4.14-4.16).

.. math::

    \\dot x_j = \\frac{K_j}{b_j} (x_0 - x_j) e^{\\kappa_j (x_0 - x_j)},\\quad
    F = K_0 x_0 e^{\\kappa_0 x_0} + \\sum_{j=1}^{2} K_j (x_0 - x_j) e^{\\kappa_j (x_0 - x_j)}

Every spring is progressive (stiffening in compression). No closed form
exists; :mod:`tissuesim.rheology.elements` integrates it (exponential
Rosenbrock-Euler, second order, stable at any step for compression).
"""

from dataclasses import dataclass

from tissuesim.rheology.base import ModelParams
from tissuesim.rheology.network import Network


@dataclass(frozen=True)
class NonlinearWiechert(ModelParams):
    """Attributes:
    k0, k1, k2: spring coefficients K0, K1, K2 [N/m].
    b1, b2: dampings [N s/m].
    kappa0, kappa1, kappa2: spring exponents [1/m] (0 gives a linear spring).
    """

    k0: float
    k1: float
    k2: float
    b1: float
    b2: float
    kappa0: float
    kappa1: float
    kappa2: float

    name = "nonlinear-wiechert"
    description = "8-parameter nonlinear Wiechert, exponential springs (Eqs. 4.14-4.16)"
    positive = ("k0", "k1", "k2", "b1", "b2")
    nonnegative = ("kappa0", "kappa1", "kappa2")

    def network(self) -> Network:
        return Network.single(
            k0=self.k0,
            kappa0=self.kappa0,
            k=(self.k1, self.k2),
            kappa=(self.kappa1, self.kappa2),
            b=(self.b1, self.b2),
        )
