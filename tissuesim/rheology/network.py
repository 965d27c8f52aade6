"""The element network every rheology model maps onto, vectorised over elements.

Every model of thesis section 1.3.1 and 4.3.1 is (or is exactly equivalent to)
a parallel network driven by the indentation depth ``x0`` [m]:

.. math::

    F = k_0 x_0 e^{\\kappa_0 x_0} + b_0 \\dot x_0
        + H(x_0 - \\delta) \\sum_j k_j d_j e^{\\kappa_j d_j},
    \\qquad
    \\dot d_j = \\dot r - \\frac{k_j}{b_j} d_j e^{\\kappa_j d_j},
    \\qquad r = \\max(x_0 - \\delta, 0)

with ``d_j = r - x_j`` the extension of the spring of Maxwell branch ``j`` and
``x_j`` the virtual point between its spring and damper (Eqs. 4.14-4.16).
``b0`` (a damper parallel to everything) serves Kelvin-Voigt and the spring-pot's fast
tail (:mod:`tissuesim.rheology.fractional`); ``delta``
(the depth at which the branches engage) serves the two-phase model only.

Arrays are shaped ``(n,)`` for per-element quantities and ``(nb, n)`` for
per-branch ones, ``n`` elements and ``nb`` branches.
"""

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True, eq=False)
class Network:
    """Per-element parameters of the parallel network, SI.

    Attributes:
        k0: equilibrium spring [N/m], shape ``(n,)``.
        kappa0: its exponential coefficient [1/m], ``(n,)``.
        b0: damper parallel to the network [N s/m], ``(n,)``.
        k: branch springs [N/m], ``(nb, n)``.
        kappa: branch exponential coefficients [1/m], ``(nb, n)``.
        b: branch dampers [N s/m], ``(nb, n)``, > 0.
        delta: depth at which the branches engage [m], ``(n,)``.
    """

    k0: np.ndarray
    kappa0: np.ndarray
    b0: np.ndarray
    k: np.ndarray
    kappa: np.ndarray
    b: np.ndarray
    delta: np.ndarray

    @property
    def n(self) -> int:
        """Number of elements."""
        return self.k0.shape[0]

    @property
    def nb(self) -> int:
        """Number of Maxwell branches."""
        return self.k.shape[0]

    @staticmethod
    def single(
        k0: float,
        kappa0: float = 0.0,
        b0: float = 0.0,
        k: tuple[float, ...] = (),
        kappa: tuple[float, ...] | None = None,
        b: tuple[float, ...] = (),
        delta: float = 0.0,
    ) -> "Network":
        """A one-element network from scalars (branch tuples of equal length)."""
        nb = len(k)
        kappa = (0.0,) * nb if kappa is None else kappa
        col = lambda values: np.asarray(values, dtype=float).reshape(nb, 1)  # noqa: E731
        return Network(
            k0=np.array([k0], dtype=float),
            kappa0=np.array([kappa0], dtype=float),
            b0=np.array([b0], dtype=float),
            k=col(k),
            kappa=col(kappa),
            b=col(b),
            delta=np.array([delta], dtype=float),
        )

    def scaled(self, factor: float | np.ndarray) -> "Network":
        """Forces scaled by ``factor`` (springs and dampers; kappa, delta kept).

        This is Eq. 4.9-4.10's area scaling: specific parameters times a cell
        or specimen area [m^2] give that cell's lumped parameters.
        """
        f = np.asarray(factor, dtype=float)
        n, nb = np.broadcast_shapes(self.k0.shape, f.shape)[0], self.nb
        per_element = lambda a: np.broadcast_to(a, (n,)).copy()  # noqa: E731
        per_branch = lambda a: np.broadcast_to(a, (nb, n)).copy()  # noqa: E731
        return Network(
            k0=per_element(self.k0 * f),
            kappa0=per_element(self.kappa0),
            b0=per_element(self.b0 * f),
            k=per_branch(self.k * f),
            kappa=per_branch(self.kappa),
            b=per_branch(self.b * f),
            delta=per_element(self.delta),
        )

    def select(self, j: int) -> "Network":
        """Element ``j`` alone, as a one-element network."""
        one = slice(j, j + 1)
        return Network(
            k0=self.k0[one],
            kappa0=self.kappa0[one],
            b0=self.b0[one],
            k=self.k[:, one],
            kappa=self.kappa[:, one],
            b=self.b[:, one],
            delta=self.delta[one],
        )

    def tile(self, n: int) -> "Network":
        """``n`` copies of a one-element network."""
        if self.n != 1:
            raise ValueError("tile() expects a one-element network")
        return Network.concat([self] * n)

    @staticmethod
    def concat(networks: list["Network"]) -> "Network":
        """Stack networks along the element axis (same number of branches)."""
        nbs = {net.nb for net in networks}
        if len(nbs) != 1:
            raise ValueError(f"cannot stack networks with {sorted(nbs)} branches")
        cat1 = lambda name: np.concatenate([getattr(n, name) for n in networks])  # noqa: E731
        cat2 = lambda name: np.concatenate([getattr(n, name) for n in networks], axis=1)  # noqa: E731
        return Network(
            k0=cat1("k0"),
            kappa0=cat1("kappa0"),
            b0=cat1("b0"),
            k=cat2("k"),
            kappa=cat2("kappa"),
            b=cat2("b"),
            delta=cat1("delta"),
        )

    @property
    def is_linear(self) -> bool:
        """True when no spring is exponential and no branch waits for a depth."""
        return not (np.any(self.kappa0) or np.any(self.kappa) or np.any(self.delta))
