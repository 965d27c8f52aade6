"""An arm following a contact-point path: planned through Pinocchio, tracked by its servos."""

from typing import TYPE_CHECKING

from tissuesim.drivers import Driver
from tissuesim.drivers.actuator import TRACKING_TOLERANCE, Actuator
from tissuesim.drivers.kinematic import CommandedDepth
from tissuesim.drivers.path import ContactPath
from tissuesim.sensors import Sensor

if TYPE_CHECKING:
    from tissuesim.session import Session


class PlannedArmDriver(Driver):
    """The scene's arm puts its contact point on ``path`` (joint plan by IK, position
    servos with velocity, integral and load feed-forward:
    :class:`~tissuesim.drivers.servo.ArmServo`); a contact point more than ``tolerance``
    [m] off its plan fails the run."""

    def __init__(self, path: ContactPath, tolerance: float = TRACKING_TOLERANCE):
        self.path, self.t, self.tolerance = path, path.t, tolerance

    def start(self, session: "Session") -> None:
        self.actuator = act = Actuator.of(session, self.tolerance)
        self.plan, self.qdot = act.plan(self.t, self.path.p_world)
        act.rest_at(self.plan.q[0])  # the arm starts at rest at the start of its plan

    def command(self, session: "Session", k: int) -> None:
        if k > 1:  # the contact point evaluated in step k-1 against its plan
            self.actuator.check_tracking(self.path.p_world[k - 1], self.t[k - 1], "its plan")
        self.actuator.set_joints(self.plan.q[k], self.qdot[k], session.tool_force)

    def sensors(self) -> list[Sensor]:
        return [CommandedDepth(self.path)]
