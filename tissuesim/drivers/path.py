"""Contact-point paths: where a driver puts the indenter's contact point, step by step."""

import math
from dataclasses import dataclass

import numpy as np

from tissuesim.errors import ProtocolError
from tissuesim.protocols import History


@dataclass(frozen=True, eq=False)
class ContactPath:
    """The contact point in the world at every physics step.

    Attributes:
        t: times [s], ``(N + 1,)``, 0 when the indenter reaches the surface
            (negative during the approach).
        p_world: contact-point positions [m], ``(N + 1, 3)``; the undeformed
            surface is z = 0.
    """

    t: np.ndarray
    p_world: np.ndarray

    @property
    def depth(self) -> np.ndarray:
        """Commanded depth below the undeformed surface [m] (negative above it)."""
        return -self.p_world[:, 2]

    @staticmethod
    def press(
        history: History, xy: tuple[float, float], clearance: float, dt: float
    ) -> "ContactPath":
        """A vertical palpation at ``xy`` [m]: from ``clearance`` [m] above the surface
        down at the protocol's first rate, then the protocol's depth history, on the
        step grid ``dt`` [s]."""
        kt, kx = history.knots_t - history.knots_t[0], history.knots_x
        if kx[0] > 0:
            raise ProtocolError("a palpation starts at the surface: the first depth must be 0")
        rate = (kx[1] - kx[0]) / (kt[1] - kt[0]) if kt.size > 1 and kx[1] > kx[0] else 1e-3
        t_approach = math.ceil(clearance / rate / dt) * dt
        n = int(round((t_approach + kt[-1]) / dt))
        t = -t_approach + dt * np.arange(n + 1)
        depth = np.where(t < 0, -clearance * (-t / t_approach), np.interp(t, kt, kx))
        p = np.empty((t.size, 3))
        p[:, 0], p[:, 1], p[:, 2] = xy[0], xy[1], -depth
        return ContactPath(t, p)
