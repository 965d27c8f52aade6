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

import numpy as np

from tissuesim.drivers import Driver
from tissuesim.errors import SceneError
from tissuesim.sensors import Sensor
from tissuesim.teleop.crtk import PSM
from tissuesim.teleop.loop import TRACE, Teleoperation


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

    def start(self, session) -> None:
        self.psm = PSM(session)
        if self.on_start is not None:
            self.on_start(self.psm)

    def command(self, session, k: int) -> None:
        self.controller(self.psm, k)
        self.psm.apply()


class TeleopColumns(Sensor):
    """The teleoperation's trace (:data:`tissuesim.teleop.loop.TRACE`) at each sample; it
    records the slave's measurement into the trace too (the session measured it)."""

    columns = TRACE

    def __init__(self, driver: "TeleopDriver"):
        self.driver = driver
        self._names = [c.name for c in TRACE]

    def read(self, session, out: np.ndarray) -> None:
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

    def start(self, session) -> None:
        sc = session.scene
        if sc.arm is None or not sc.arm.rcm:
            raise SceneError("teleoperation drives the PSM (arm 'psm')")
        self.psm = PSM(session)
        self._tip = session.data.site_xpos[session.tcp]
        self._p_surface_base = sc.to_base(sc.p_surface_world)
        self._R_bw = sc.T_world_base[:3, :3].T
        self.q_surface = sc.arm.ik(self._p_surface_base, sc.arm.home, active=(0, 1, 2))
        self.shaft = np.zeros(sc.arm.nq)
        self.shaft[2] = 1.0  # along the shaft only the insertion moves the tip (the RCM)

    def depth(self) -> float:
        """The contact point's depth below the undeformed surface (z = 0) [m]."""
        return -float(self._tip[2])

    def command(self, session, k: int) -> None:
        depth, rate, x, y = self.loop.tick(k, self.depth(), session.tool_force)
        if self.cartesian:
            p = self._p_surface_base + self._R_bw @ np.array([x, y, -depth])
            self.psm.servo_cp(p, self._R_bw @ np.array([0.0, 0.0, -rate]))
        else:
            self.psm.servo_jp(self.q_surface + depth * self.shaft, rate * self.shaft)
        self.psm.apply()

    def sensors(self) -> list[Sensor]:
        return [TeleopColumns(self)]
