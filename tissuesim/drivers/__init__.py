"""What moves the indenter in a session: one small class per kind of driver.

A driver knows the time of every physics step it runs (``t``: ``t[0]`` is
the initial state, step ``k`` reaches ``t[k]``; samples with ``t >= 0`` are
recorded: before that is the approach) and sets the actuation before each
step (:meth:`Driver.command`), reading what it needs from the session (the
contact point, the tool's force sensor).

- :class:`~tissuesim.drivers.kinematic.KinematicDriver`: the kinematic
  (mocap) indenter follows a contact-point path exactly;
- :class:`~tissuesim.drivers.planned_arm.PlannedArmDriver`: an arm follows the
  path, planned through Pinocchio and tracked by its joint servos;
- :class:`~tissuesim.drivers.force_control.ForceControlDriver`: the thesis's
  chapter 5 force controller closes the loop on the measured force.

Each moves the indenter through one :class:`~tissuesim.drivers.actuator.Actuator`
(the mocap body or the arm's servos, the base transform, the tool shaft, the
tracking check).
"""

from abc import ABC, abstractmethod
from typing import TYPE_CHECKING

import numpy as np

from tissuesim.sensors import Sensor

if TYPE_CHECKING:
    from tissuesim.session import Session


class Driver(ABC):
    """Attributes:
    t: time of every step [s], ``(N + 1,)``; step ``k`` runs from ``t[k-1]`` to ``t[k]``.
    """

    t: np.ndarray

    def start(self, session: "Session") -> None:  # noqa: B027 - optional hook
        """Called after the scene is reset, before the first evaluation."""

    @abstractmethod
    def command(self, session: "Session", k: int) -> None:
        """Set the actuation for step ``k`` (1..N), the step that reaches ``t[k]``."""

    def sensors(self) -> list[Sensor]:
        """Read-outs of this driver's own (commanded depth, desired force...)."""
        return []
