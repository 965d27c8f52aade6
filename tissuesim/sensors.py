"""Read-outs of a session: small objects that each declare the named series they fill.

One list of sensors feeds everything a run produces: the recording's
columns, the CSV, the JSON summary and the rerun streams all come from
their :class:`Column` declarations, so a new read-out is one class. Each
sensor fills its slice of a preallocated row once per recorded step (no
allocation per step).

Forces are positive when the indenter presses the tissue. A sample holds the
state MuJoCo evaluated in that step: the kinematics, the tissue's response
and the sensors at the same configuration.
"""

from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from tissuesim.session import Session


@dataclass(frozen=True)
class Column:
    """A recorded series.

    Attributes:
        name: CSV header, with its SI unit as suffix (``force_N``).
        unit: SI unit (``N``, ``m``, ``rad``).
        path: rerun entity path (``forces/tissue_reaction``).
        doc: what it is.
    """

    name: str
    unit: str
    path: str
    doc: str


class Sensor(ABC):
    """A read-out: :attr:`columns` and :meth:`read` filling ``len(columns)`` values."""

    columns: tuple[Column, ...] = ()

    def start(self, session: "Session") -> None:  # noqa: B027 - optional hook
        """Called once at rest before the first step (e.g. to tare)."""

    @abstractmethod
    def read(self, session: "Session", out: np.ndarray) -> None:
        """Write this step's values into ``out`` (its slice of the row)."""


class ContactDepth(Sensor):
    """Depth of the indenter's contact point below the undeformed surface."""

    columns = (Column("depth_m", "m", "depth/contact_point", "contact-point depth"),)

    def start(self, session: "Session") -> None:
        self._p = session.data.site_xpos[session.tcp]

    def read(self, session: "Session", out: np.ndarray) -> None:
        out[0] = -self._p[2]


class TissueReaction(Sensor):
    """The tissue's reaction: the sum of the element forces (Eq. 4.17) and membrane."""

    columns = (Column("force_N", "N", "forces/tissue_reaction", "tissue reaction"),)

    def read(self, session: "Session", out: np.ndarray) -> None:
        out[0] = session.tissue.reaction


class ContactForce(Sensor):
    """The force the indenter presses the surface with (MuJoCo contact, or the
    quasi-static surface's constraint forces)."""

    columns = (Column("contact_force_N", "N", "forces/contact", "indenter contact force"),)

    def read(self, session: "Session", out: np.ndarray) -> None:
        out[0] = session.tissue.contact_force


class ArmForce(Sensor):
    """The force/torque sensor at the indenter's attachment, along world -z, tared at rest."""

    columns = (Column("arm_force_N", "N", "forces/arm_side", "F/T sensor force (tared)"),)

    def read(self, session: "Session", out: np.ndarray) -> None:
        out[0] = session.tool_force


class TipPosition(Sensor):
    """The contact point in the world."""

    columns = tuple(Column(f"tip_{a}_m", "m", f"tip/{a}", f"contact point {a}") for a in "xyz")

    def start(self, session: "Session") -> None:
        self._p = session.data.site_xpos[session.tcp]

    def read(self, session: "Session", out: np.ndarray) -> None:
        out[:] = self._p


class DeepestNode(Sensor):
    """Depth of the deepest surface node."""

    columns = (Column("max_node_depth_m", "m", "depth/deepest_node", "deepest node"),)

    def read(self, session: "Session", out: np.ndarray) -> None:
        out[0] = session.tissue.deepest


class LayerStrain(Sensor):
    """The layer's largest equivalent strain (pressure over the small-strain modulus's
    law, :mod:`tissuesim.tissue.layer`): what the node law is evaluated at."""

    columns = (Column("max_strain", "1", "tissue/max_strain", "largest equivalent strain"),)

    def read(self, session: "Session", out: np.ndarray) -> None:
        out[0] = session.tissue.max_strain


class CentreBranches(Sensor):
    """Forces in the Maxwell branches of the node nearest the patch centre."""

    def __init__(self, nb: int):
        self.columns = tuple(
            Column(
                f"centre_branch_{j + 1}_N",
                "N",
                f"centre_node/branch_{j + 1}",
                f"centre node, Maxwell branch {j + 1}",
            )
            for j in range(nb)
        )

    def start(self, session: "Session") -> None:
        i = session.scene.spec.grid.centre_node()
        self._f = session.tissue.elements.branch_forces[:, i]

    def read(self, session: "Session", out: np.ndarray) -> None:
        out[:] = self._f


class Joints(Sensor):
    """The arm's joint positions, in Pinocchio's order (rad or m)."""

    def __init__(self, names: list[str], units: list[str]):
        self.names = names
        self.columns = tuple(
            Column(f"q_{n.split('/')[-1]}_{u}", u, f"joints/{n.split('/')[-1]}", f"joint {n}")
            for n, u in zip(names, units, strict=True)
        )

    def start(self, session: "Session") -> None:
        m = session.model
        adr = np.array([m.joint(n).qposadr[0] for n in self.names])
        contiguous = np.array_equal(adr, np.arange(adr[0], adr[0] + adr.size))
        self._q = session.data.qpos[adr[0] : adr[0] + adr.size] if contiguous else None
        self._adr = adr

    def read(self, session: "Session", out: np.ndarray) -> None:
        out[:] = self._q if self._q is not None else session.data.qpos[self._adr]
