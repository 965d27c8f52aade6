"""The chapter 5 force controller closing its loop in the MuJoCo scene (thesis Fig. 5.5).

Each 1 ms step the measured force is, with an arm, its F/T sensor's (tared);
with the kinematic indenter, which carries no sensor, the tissue reaction. It
is low-passed (the raw reading carries the arm's 1 kHz dynamics, which the
1 ms loop cannot act on without chattering). A reference tissue model (the
lumped element of the patch: specific parameters x patch area) is stepped to
the measured depth of the contact point and supplies ``x1, x2``;
``u = u_eq + du`` as in :mod:`tissuesim.control.closed_loop`, rate-limited;
the commanded depth advances by ``u Ts``. The kinematic indenter follows it
directly; the PSM follows it along its tool shaft (for an RCM arm only the
insertion changes along the shaft line) through its
:class:`~tissuesim.drivers.actuator.Actuator`.
"""

import math
from typing import TYPE_CHECKING

import numpy as np

from tissuesim.control.closed_loop import control_input
from tissuesim.control.pdc import PDC
from tissuesim.control.tp import TPModel
from tissuesim.drivers import Driver
from tissuesim.drivers.actuator import Actuator
from tissuesim.errors import ParameterError
from tissuesim.rheology import Elements, NonlinearWiechert
from tissuesim.sensors import Column, Sensor

if TYPE_CHECKING:
    from tissuesim.session import Session

FILTER_TAU = 0.005
"""[s] first-order low-pass of the measured force fed back."""

MAX_RATE = 0.02
"""[m/s] indentation-rate limit of the command (20 mm/s: a plausible tool speed)."""


class DesiredForce(Sensor):
    columns = (
        Column("force_desired_N", "N", "forces/desired", "desired force"),
        Column("depth_cmd_m", "m", "depth/commanded", "commanded depth"),
    )

    def __init__(self, driver: "ForceControlDriver"):
        self.driver = driver

    def read(self, session: "Session", out) -> None:
        out[0] = self.driver.f_desired[session.k]
        out[1] = self.driver.depth_command


class ForceLaw:
    """The chapter 5 law as a driver runs it each 1 ms step: the measured force
    low-passed (time constant ``filter_tau`` [s]), a reference element of lumped
    parameters ``ref`` stepped to the measured depth supplies ``x1, x2``, and the
    indentation rate ``u`` [m/s] of :func:`~tissuesim.control.closed_loop.control_input`
    limited to ``max_rate`` [m/s]."""

    def __init__(self, ref: NonlinearWiechert, tp, pdc, ts: float, filter_tau, max_rate):
        self.ref_params, self.tp, self.pdc, self.ts = ref, tp, pdc, ts
        self.ref = Elements(ref.network())
        self.alpha = 1.0 - math.exp(-ts / filter_tau) if filter_tau else 1.0
        self.max_rate = max_rate
        self.f_meas = 0.0  # [N] the filtered force

    def rate(self, f_raw, depth: float, f_from: float, f_to: float, dt: float) -> float:
        """``u`` [m/s] towards the desired force ``f_from -> f_to`` [N], the reference
        stepped by ``dt`` [s] (0: it starts) to ``depth`` [m]; ``f_raw`` [N] is filtered
        in first (None: no reading yet)."""
        if f_raw is not None:
            self.f_meas += (f_raw - self.f_meas) * self.alpha
        ref = self.ref
        ref.step(max(depth, 0.0), dt)
        x1, x2 = ref.x0[0] - ref.d[:, 0]
        u = control_input(
            self.ref_params,
            ref.x0[0],
            x1,
            x2,
            self.f_meas,
            f_from,
            f_to,
            self.tp,
            self.pdc,
            self.ts,
        )
        return min(max(u, -self.max_rate), self.max_rate)

    def reset(self) -> None:
        """Off the tissue: the filter and the reference element back at rest."""
        self.f_meas = 0.0
        self.ref.reset()


class ForceControlDriver(Driver):
    """Track ``f_desired`` [N] at times ``t`` [s] on the tissue of specific parameters
    ``specific`` with the TP model ``tp`` and PDC gains ``pdc``."""

    def __init__(
        self,
        t: np.ndarray,
        f_desired: np.ndarray,
        specific: NonlinearWiechert,
        tp: TPModel,
        pdc: PDC,
        filter_tau: float = FILTER_TAU,
        max_rate: float = MAX_RATE,
    ):
        self.t, self.f_desired = t, f_desired
        self.specific, self.tp, self.pdc = specific, tp, pdc
        self.filter_tau, self.max_rate = filter_tau, max_rate
        self.depth_command = 0.0

    def start(self, session: "Session") -> None:
        sc = session.scene
        if sc.arm is not None and not sc.arm.rcm:
            raise ParameterError("arm", "force control in the scene drives 'mocap' or an RCM arm")
        grid = sc.spec.grid
        self.ts = session.model.opt.timestep
        ref = self.specific.scaled(grid.size[0] * grid.size[1])  # the patch's lumped element
        self.law = ForceLaw(ref, self.tp, self.pdc, self.ts, self.filter_tau, self.max_rate)
        self.actuator = act = Actuator.of(session)
        self.p_surface = sc.p_surface_world
        if sc.arm is not None:
            self.q_surface = act.surface_joints(self.p_surface)

    def command(self, session: "Session", k: int) -> None:
        act = self.actuator
        f_raw = None  # the force measured in the last step, from the second step on
        if k > 1:
            f_raw = session.tool_force if act.arm is not None else session.tissue.reaction
        dt = self.ts if k > 1 else 0.0
        u = self.law.rate(f_raw, act.depth(), self.f_desired[k - 1], self.f_desired[k], dt)
        self.depth_command += u * self.ts
        if act.arm is None:
            p = self.p_surface
            act.place((p[0], p[1], -self.depth_command))
        else:  # along the shaft the insertion alone moves the tip
            shaft = act.shaft
            q = self.q_surface + self.depth_command * shaft
            act.set_joints(q, u * shaft, self.law.f_meas)

    def sensors(self) -> list[Sensor]:
        return [DesiredForce(self)]
