"""Sliding at constant force: a lateral path with the thesis's chapter 5 controller on depth.

The contact point follows a precomputed base path (lateral position and a
base height: lifted while travelling, the surface while in contact); while
the controller is engaged the commanded depth below that base comes from the
force controller of :class:`~tissuesim.drivers.force_control.ForceControlDriver`
(same law, :func:`~tissuesim.control.closed_loop.control_input`: a reference
element stepped to the measured contact-point depth supplies ``x1, x2``; the
measured force is low-passed; the rate is limited), tracking ``f_desired``.
The force fed back is the scan's sensor reading (noise and resolution
included), the force an operator's system would have.

The kinematic indenter goes where the path and the depth put it. The PSM
follows the base path planned by IK (``Arm.plan_tcp``: wrist straight) and
adds the commanded depth along its shaft, through the remote centre (the
insertion moves alone), as the thesis's palpation does.
"""

import math
from typing import TYPE_CHECKING

import numpy as np

from tissuesim.control.pdc import PDC
from tissuesim.control.tp import TPModel
from tissuesim.drivers import Driver
from tissuesim.drivers.actuator import Actuator
from tissuesim.drivers.force_control import FILTER_TAU, MAX_RATE, DesiredForce, ForceLaw
from tissuesim.errors import ParameterError
from tissuesim.rheology import NonlinearWiechert
from tissuesim.sensors import Sensor

if TYPE_CHECKING:
    from tissuesim.session import Session


class SlidingForceDriver(Driver):
    """Follow ``p_base`` [m] ``(N + 1, 3)`` (world, surface z = 0) at times ``t`` [s];
    where ``engaged``, add the depth the controller commands to track ``f_desired`` [N].

    Args:
        ref: lumped parameters of the reference element (the tissue under the probe).
        tp, pdc: the TP model and PDC gains designed for ``ref``'s c0 range.
        sensor: a :class:`~tissuesim.scan.sensor.MeasuredForce` (its last reading is fed back).
        extra: more sensors to record (e.g. the scan's schedule).
        max_depth: the commanded depth's limit [m] (along the shaft for the PSM).
    """

    def __init__(
        self,
        t: np.ndarray,
        p_base: np.ndarray,
        engaged: np.ndarray,
        f_desired: np.ndarray,
        ref: NonlinearWiechert,
        tp: TPModel,
        pdc: PDC,
        sensor,
        extra: tuple = (),
        filter_tau: float = FILTER_TAU,
        max_rate: float = MAX_RATE,
        max_depth: float = math.inf,
    ):
        if not isinstance(ref, NonlinearWiechert):
            raise ParameterError("tissue", "force control needs a nonlinear-wiechert tissue")
        self.t, self.p_base, self.engaged, self.f_desired = t, p_base, engaged, f_desired
        self.ref_params, self.tp, self.pdc, self.sensor = ref, tp, pdc, sensor
        self.extra = list(extra)
        self.filter_tau, self.max_rate, self.max_depth = filter_tau, max_rate, max_depth
        self.depth_command = 0.0

    def start(self, session: "Session") -> None:
        sc = session.scene
        if sc.arm is not None and not sc.arm.rcm:
            raise ParameterError("arm", "sliding force control drives 'mocap' or an RCM arm")
        self.ts = session.timestep
        self.law = ForceLaw(
            self.ref_params, self.tp, self.pdc, self.ts, self.filter_tau, self.max_rate
        )
        self.depth_command = 0.0
        self.actuator = act = Actuator.of(session)
        if sc.arm is not None:
            self.plan, self.qdot = act.plan(self.t, self.p_base)
            act.rest_at(self.plan.q[0])
        self._actuate(session, 0, 0.0)

    def command(self, session: "Session", k: int) -> None:
        u = 0.0
        if self.engaged[k]:
            dt = self.ts if self.engaged[k - 1] else 0.0  # the reference starts on contact
            f0, f1 = self.f_desired[k - 1], self.f_desired[k]
            u = self.law.rate(self.sensor.value, self.actuator.depth(), f0, f1, dt)
            # a safety limit, as a real controller has: never deeper than max_depth
            self.depth_command = min(max(self.depth_command + u * self.ts, 0.0), self.max_depth)
        else:
            self.depth_command = 0.0
            self.law.reset()
        self._actuate(session, k, u)

    def _actuate(self, session: "Session", k: int, u: float) -> None:
        act = self.actuator
        if act.arm is None:
            p = self.p_base[k]
            act.place((p[0], p[1], p[2] - self.depth_command))
        else:  # the commanded depth along the shaft: the insertion alone moves
            shaft = act.shaft
            q = self.plan.q[k] + self.depth_command * shaft
            act.set_joints(q, self.qdot[k] + u * shaft, session.tool_force)

    def sensors(self) -> list[Sensor]:
        return [DesiredForce(self), self.sensor, *self.extra]
