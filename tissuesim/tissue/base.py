"""What every tissue model attached to a MuJoCo scene shares: its elements and the callback.

A tissue owns MuJoCo's passive callback (process-wide: one tissue at a time,
:meth:`Tissue.attached`), advances its elements exactly once per physics step
(at the first evaluation at a new ``data.time``; repeated evaluations within
a step reuse the forces), and reports errors after the step
(:meth:`Tissue.check`): an exception must not escape into MuJoCo's C code, a
time that goes backwards means MuJoCo reset a diverged simulation, and a
MuJoCo warning is an error too.
"""

import contextlib
from abc import ABC, abstractmethod
from typing import ClassVar

import mujoco
import numpy as np

from tissuesim.errors import SimulationError, TissueSimError
from tissuesim.mjwarnings import raise_on_warnings
from tissuesim.rheology import Elements, ModelParams, Network
from tissuesim.tissue.grid import GridSpec


def cell_network(grid: GridSpec, tissue: ModelParams | Network) -> Network:
    """The grid's elements: specific (per m^2) parameters x cell area (Eqs. 4.9, 4.17),
    the same for every node, or a per-node network (already per cell) as given."""
    if isinstance(tissue, Network):
        if tissue.n != grid.n:
            raise SimulationError(f"a per-node network needs {grid.n} elements, got {tissue.n}")
        return tissue
    return tissue.scaled(grid.cell_area).network().tile(grid.n)


class Tissue(ABC):
    """A distributed tissue in a compiled scene.

    Args:
        model: the compiled scene.
        grid: the surface grid.
        tissue: specific (per m^2) parameters, or a per-node network.
    """

    mode: ClassVar[str]

    @staticmethod
    @abstractmethod
    def insert_mjcf(root, scene) -> None:
        """Put this tissue's MuJoCo parts into the composed scene ``root`` (its
        ``dm_control.mjcf`` root, the tissue body's placeholder block removed; ``scene``:
        the :class:`tissuesim.scene.Scene` being built)."""

    @staticmethod  # noqa: B027 - most tissues add nothing here
    def finish_spec(spec: mujoco.MjSpec, scene) -> None:
        """Add to ``spec`` (MuJoCo's model spec of the scene, parsed from the MJCF that
        :meth:`insert_mjcf` completed) the parts too many for dm_control to write in
        time; by default none."""

    @classmethod
    @abstractmethod
    def from_scene(cls, scene, model: mujoco.MjModel, tissue) -> "Tissue":
        """The tissue of ``scene`` on its compiled ``model``."""

    def __init__(self, model: mujoco.MjModel, grid: GridSpec, tissue: ModelParams | Network):
        self.model, self.grid = model, grid
        self.elements = Elements(cell_network(grid, tissue))
        self.error: Exception | None = None
        self._t: float | None = None

    # ---------------------------------------------------------- read-outs
    @abstractmethod
    def depths(self, data: mujoco.MjData) -> np.ndarray:
        """Node depths below the undeformed surface [m] (positive into the tissue)."""

    def notes(self) -> list[str]:
        """What the run met that its user should know (e.g. the indenter reached the
        patch edge), one sentence each; empty by default."""
        return []

    def update_visual(self) -> None:  # noqa: B027 - a tissue whose nodes are bodies needs none
        """Refresh what MuJoCo's viewer draws of the surface from the node depths."""

    @property
    def deepest(self) -> float:
        """Depth of the deepest node [m] at the last evaluation."""
        return float(self.elements.x0.max())

    @property
    @abstractmethod
    def reaction(self) -> float:
        """Tissue reaction [N]: the sum of the element forces (Eq. 4.17), plus the net
        lateral (membrane) force when coupling is on: all the tissue pushes back with."""

    @property
    @abstractmethod
    def contact_force(self) -> float:
        """Force [N] the indenter presses the surface with (positive pressing)."""

    # ----------------------------------------------------------- callback
    def passive(self, m: mujoco.MjModel, d: mujoco.MjData) -> None:
        """mjcb_passive: advance once per step, apply the forces."""
        if m._address != self.model._address:
            return
        try:
            new = self._t is None or d.time != self._t
            if new:
                h = 0.0 if self._t is None else d.time - self._t
                if h < 0:
                    raise SimulationError(
                        f"simulation time went back from {self._t:.6f} s to {d.time:.6f} s "
                        "(MuJoCo reset a diverged simulation)"
                    )
                self._advance(m, d, h)
                self._t = d.time
            self._apply(m, d, new)
        except Exception as exc:  # noqa: BLE001 - an exception must not escape into C
            self.error = exc

    @abstractmethod
    def _advance(self, m: mujoco.MjModel, d: mujoco.MjData, h: float) -> None:
        """Step the elements by ``h`` [s] (0: the first evaluation)."""

    @abstractmethod
    def _apply(self, m: mujoco.MjModel, d: mujoco.MjData, new_step: bool) -> None:
        """Put this step's forces into MuJoCo (every evaluation)."""

    @contextlib.contextmanager
    def attached(self):
        """Own MuJoCo's passive callback for the duration of the block."""
        if mujoco.get_mjcb_passive() is not None:
            raise SimulationError("another MuJoCo passive callback is installed")
        mujoco.set_mjcb_passive(self.passive)
        try:
            yield self
        finally:
            mujoco.set_mjcb_passive(None)

    def check(self, data: mujoco.MjData) -> None:
        """Raise what the callback caught, or a MuJoCo warning, after a step."""
        if self.error is not None:
            err, self.error = self.error, None
            if isinstance(err, TissueSimError):
                raise err
            raise SimulationError(f"tissue callback failed: {err!r}") from err
        if data.warning.number.any():  # the vector read: a Python loop over it costs 60 us
            raise_on_warnings(self.model, data)
