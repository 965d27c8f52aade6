"""The slave side of a teleoperation in a session: the PSM driven through its CRTK interface.

- :class:`CRTKDriver`: any controller that commands the PSM with CRTK names
  (:class:`tissuesim.teleop.crtk.PSM`) once per physics step (the UDP bridge
  is one);
- :class:`TeleopDriver`: the slave of a :class:`~tissuesim.teleop.loop.Teleoperation`:
  every step it hands the loop the contact point's depth and the F/T
  sensor's force (the tool force, tared, along world -z) and servos the arm
  to the loop's command: along the tool shaft in the 1-DoF mode (for an RCM
  arm above the patch only the insertion moves, with velocity feed-forward),
  to the contact point's Cartesian target in the 3-DoF mode.
"""

from collections.abc import Callable
from typing import TYPE_CHECKING

import numpy as np

from tissuesim.drivers import Driver
from tissuesim.errors import SceneError
from tissuesim.sensors import Sensor
from tissuesim.teleop.crtk import PSM
from tissuesim.teleop.loop import TRACE, Teleoperation

if TYPE_CHECKING:
    from tissuesim.session import Session


class CRTKDriver(Driver):
    """Call ``controller(psm, k)`` before every physics step ``k`` at times ``t`` [s]; the
    PSM then servos to the last CRTK command. ``on_start(psm)`` runs once at rest."""

    def __init__(
        self,
        t: np.ndarray,
        controller: Callable[[PSM, int], None],
        on_start: Callable[[PSM], None] | None = None,
    ):
        self.t, self.controller, self.on_start = t, controller, on_start
        self.psm: PSM | None = None

    def start(self, session: "Session") -> None:
        self.psm = PSM(session)
        if self.on_start is not None:
            self.on_start(self.psm)

    def command(self, session: "Session", k: int) -> None:
        self.controller(self.psm, k)
        self.psm.apply()


class TeleopColumns(Sensor):
    """The teleoperation's trace (:data:`tissuesim.teleop.loop.TRACE`) at each sample; it
    records the slave's measurement into the trace too (the session measured it)."""

    columns = TRACE

    def __init__(self, driver: "TeleopDriver"):
        self.driver = driver
        self._names = [c.name for c in TRACE]

    def read(self, session: "Session", out: np.ndarray) -> None:
        loop, k = self.driver.loop, session.k
        loop.observe(k, self.driver.depth(), session.tool_force)
        series = loop.trace.series
        for i, name in enumerate(self._names):
            out[i] = series[name][k]


class TeleopDriver(Driver):
    """The PSM as the slave of ``loop`` (its ticks are the session's steps)."""

    def __init__(self, loop: Teleoperation):
        self.loop, self.t = loop, loop.trace.t
        self.cartesian = loop.device.spec.lateral

    def start(self, session: "Session") -> None:
        sc = session.scene
        if sc.arm is None or not sc.arm.rcm:
            raise SceneError("teleoperation drives the PSM (arm 'psm')")
        self.psm = PSM(session)
        self.actuator = act = self.psm.actuator
        self._p_surface_base = act.to_base(sc.p_surface_world)
        self.q_surface = act.surface_joints(sc.p_surface_world)
        self.shaft = act.shaft  # along the shaft only the insertion moves the tip (the RCM)

    def depth(self) -> float:
        """The contact point's depth below the undeformed surface (z = 0) [m]."""
        return self.actuator.depth()

    def command(self, session: "Session", k: int) -> None:
        depth, rate, x, y = self.loop.tick(k, self.depth(), session.tool_force)
        if self.cartesian:
            R_bw = self.actuator.R_bw
            p = self._p_surface_base + R_bw @ np.array([x, y, -depth])
            self.psm.servo_cp(p, R_bw @ np.array([0.0, 0.0, -rate]))
        else:
            self.psm.servo_jp(self.q_surface + depth * self.shaft, rate * self.shaft)
        self.psm.apply()

    def sensors(self) -> list[Sensor]:
        return [TeleopColumns(self)]
