"""One lumped tissue element under a flat tool, with the quasi-static surface's contact law.

The same compiled law as every node of the quasi-static tissue
(:func:`tissuesim.rheology.kernel.contact_advance`, Eqs. 4.14-4.16): each
step the surface goes to the deeper of the tool and its own free position
(where the element's force is zero), so the tool only pushes and a released
surface recovers at the tissue's own pace. A sample of the thesis's study is
one such element (each "modeled as a single nonlinear Wiechert element",
thesis section 6.3.2), and a tool pressing it uniformly is exactly this.

The force is linear in a common factor of every stiffness and damping (the
branch dynamics depend only on ``k/b``), so :attr:`scale` multiplies the
force and tangent of an unchanged state: model updates by a stiffness scale
do not need a new element.
"""

import numpy as np

from tissuesim.errors import ModelValidityError, SimulationError
from tissuesim.rheology import Elements, ModelParams, kernel
from tissuesim.rheology.elements import overflow_message


class ContactElement:
    """A lumped element ``params`` (SI, lumped) pressed by a flat tool; ``scale`` times
    its force (1: as given)."""

    def __init__(self, params: ModelParams, scale: float = 1.0):
        self.params = params
        self.elements = Elements(params.network())
        self.scale = scale
        self._surface = np.zeros(1)
        self._touch = np.zeros(1, dtype=np.uint8)
        self._totals = np.zeros(2)
        self._scratch = kernel.contact_scratch(1, self.elements.network.nb)

    def reset(self) -> None:
        self.elements.reset()
        self._touch[0] = 0

    def step(self, tool_depth: float, h: float) -> float:
        """Advance ``h`` [s] with the tool at ``tool_depth`` [m] (negative: above the
        undeformed surface); the force on the tool [N] (>= 0)."""
        e = self.elements
        self._surface[0] = tool_depth
        code = kernel.contact_advance(
            self._surface,
            h,
            e.pe,
            e.pb,
            e.pid,
            e.gated,
            e.se,
            e.sb,
            self._touch,
            self._totals,
            self._scratch,
        )
        if code == 1:
            raise ModelValidityError(overflow_message(e.x0))
        if code == 2:
            raise SimulationError("the free surface of a lumped element did not converge")
        return self.force

    @property
    def force(self) -> float:
        """[N] on the tool (0 when the surface has left it)."""
        return self.scale * float(self.elements.force[0]) if self._touch[0] else 0.0

    @property
    def tangent(self) -> float:
        """dF/d(depth) of the last step [N/m] while touching (0 otherwise)."""
        return self.scale * float(self.elements.se[4, 0]) if self._touch[0] else 0.0

    @property
    def surface(self) -> float:
        """Depth of the surface [m]."""
        return float(self.elements.x0[0])

    @property
    def touching(self) -> bool:
        return bool(self._touch[0])
