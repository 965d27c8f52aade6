"""The kinematic indenter (``--arm mocap``): it follows its path exactly."""

from typing import TYPE_CHECKING

from tissuesim.drivers import Driver
from tissuesim.drivers.actuator import Actuator
from tissuesim.drivers.path import ContactPath
from tissuesim.sensors import Column, Sensor

if TYPE_CHECKING:
    from tissuesim.session import Session


class CommandedDepth(Sensor):
    """The path's depth at this step."""

    columns = (Column("depth_cmd_m", "m", "depth/commanded", "commanded depth"),)

    def __init__(self, path: ContactPath):
        self.depth = path.depth

    def read(self, session: "Session", out) -> None:
        out[0] = self.depth[session.k]


class KinematicDriver(Driver):
    """A mocap indenter whose contact point is at ``path.p_world[k]`` in step ``k``."""

    def __init__(self, path: ContactPath):
        self.path, self.t = path, path.t

    def start(self, session: "Session") -> None:
        self.actuator = Actuator.of(session)
        self.command(session, 0)

    def command(self, session: "Session", k: int) -> None:
        self.actuator.place(self.path.p_world[k])

    def sensors(self) -> list[Sensor]:
        return [CommandedDepth(self.path)]
