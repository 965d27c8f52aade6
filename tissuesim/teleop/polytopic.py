"""The tissue rendered through its polytopic (TP) model, as the thesis's study did.

The study's virtual tissues were "rendered through their polytopic (TP)
models, driven by the MTM's position and velocity" (thesis section 6.4;
docs/thesis.md section 9). Here: the nonlinear Wiechert element's qLPV form
(Eq. 5.2, :class:`tissuesim.control.qlpv.WiechertQLPV`: states ``x0, x1, x2``,
input the indentation rate, parameters ``p1 = exp(kappa1 (x0 - x1))``,
``p2 = exp(kappa2 (x0 - x2))``, ``p3 = exp(kappa0 x0)``) is turned by the TP
model transformation (:func:`tissuesim.control.tp.transform`) into 2 x 2 x 2
vertex systems over the domain the depth range spans, each vertex discretised
by a zero-order hold at the tick (Eq. 5.5), and blended every tick with the
weights of the current state.

Contact is the thesis's, simplified: the depth is clamped at the surface
(the model is driven by ``max(depth, 0)``) and a negative model force is
rendered as zero; the free surface's own recovery (which
:class:`~tissuesim.teleop.contact.ContactElement` solves exactly) is not
modelled. States that leave the domain are clipped to it for the weights (deeper than
:data:`DOMAIN_DEPTH` the rendering is an extrapolation).
"""

import math

import numpy as np
from scipy.linalg import expm

from tissuesim.control import qlpv, tp
from tissuesim.rheology import NonlinearWiechert
from tissuesim.teleop.scaling import STUDY_DEPTH

DOMAIN_DEPTH = 1.5 * STUDY_DEPTH
"""[m] depth range of the domain: the study's 4 mm with room for overshoot. Blending
zero-order-hold vertices is not the zero-order hold of the blend, and with ``exp(kappa d)``
spanning orders of magnitude the difference grows fast with the domain: on a 1 s press to
4 mm, against the element engine, 0.3 % (6 mm domain) but 27 % (10 mm) for sample 3 of
Table 6.3 (kappa1 = 1560 1/m), measured."""

DOMAIN_LOW = 0.9
"""Lower end of every parameter's range (Table 5.1 starts its p domains at 0.9)."""


class PolytopicModel:
    """Render the nonlinear Wiechert ``model`` (lumped, SI) through its TP model; same
    interface as :class:`~tissuesim.teleop.contact.ContactElement` (``step``, ``force``,
    ``scale``)."""

    def __init__(self, model: NonlinearWiechert, dt: float = qlpv.TS, depth: float = DOMAIN_DEPTH):
        if not isinstance(model, NonlinearWiechert):
            from tissuesim.errors import ParameterError

            raise ParameterError(
                "renderer", "the polytopic renderer needs a nonlinear-wiechert set"
            )
        self.model, self.dt = model, dt
        m = model
        hi = [math.exp(k * depth) for k in (m.kappa1, m.kappa2, m.kappa0)]
        self.domain = [(DOMAIN_LOW, max(h, DOMAIN_LOW * 1.001)) for h in hi]
        self.tp = tp.transform(qlpv.WiechertQLPV(model).system, self.domain, points=5)
        ad, bd, c = [], [], []
        for S in self.tp.vertices():
            A, B, C = S[:3, :3], S[:3, 3:], S[3:, :3]
            M = np.zeros((4, 4))
            M[:3, :3], M[:3, 3:] = A, B
            E = expm(M * dt)  # zero-order hold (Eq. 5.5)
            ad.append(E[:3, :3])
            bd.append(E[:3, 3])
            c.append(C[0])
        self._ad, self._bd, self._c = np.array(ad), np.array(bd), np.array(c)
        self._lo = np.array([d[0] for d in self.domain])
        self._hi = np.array([d[1] for d in self.domain])
        self._k = np.array([m.kappa1, m.kappa2, m.kappa0])
        self.x = np.zeros(3)
        self.scale = 1.0
        self._force = 0.0
        self._depth = 0.0

    def reset(self) -> None:
        self.x[:] = 0.0
        self._force = self._depth = 0.0

    def _weights(self) -> np.ndarray:
        x0, x1, x2 = self.x
        p = np.exp(self._k * np.array([x0 - x1, x0 - x2, x0]))
        return self.tp.vertex_weights(np.clip(p, self._lo, self._hi))

    def step(self, tool_depth: float, h: float) -> float:
        """Advance one tick with the tool at ``tool_depth`` [m]; the force [N] (>= 0).
        ``h`` must be the tick the vertices were discretised for (or 0 at the start)."""
        depth = max(tool_depth, 0.0)
        u = (depth - self._depth) / h if h > 0 else 0.0
        self._depth = depth
        if h > 0:
            w = self._weights()
            self.x = (
                np.tensordot(w, self._ad, axes=1) @ self.x + np.tensordot(w, self._bd, axes=1) * u
            )
        else:
            self.x[0] = depth
        f = float(np.tensordot(self._weights(), self._c, axes=1) @ self.x)
        self._force = max(f, 0.0)
        return self.force

    @property
    def force(self) -> float:
        return self.scale * self._force
