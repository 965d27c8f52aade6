"""A Python API on the simulated PSM with the CRTK names the dVRK uses.

The Collaborative Robotics Toolkit's convention (``collaborative-robotics/
documentation``, ``docs/pages/api-robot-motion.rst``; adopted by the dVRK in
its release 2.0, wiki page "API 2.x"; docs/data.md): a name is *level* ``_``
*space* *type*, e.g. ``measured_cp`` (the Cartesian position read from the
sensors) or ``servo_jp`` (a joint position stream applied directly, at about
the controller's rate). :class:`PSM` offers

- queries ``measured_js``, ``setpoint_js``, ``measured_cp``, ``setpoint_cp``,
  ``measured_cf``;
- commands ``servo_jp``, ``servo_cp``, ``servo_cf`` and ``hold``.

Frames and units (SI): Cartesian positions are the indenter's contact point
(the TCP) in the arm's base frame, which for the PSM is the remote centre of
motion (docs/psm.md; see :mod:`tissuesim.frames`), as 4 x 4 transforms.
``measured_cf`` is the force [N] and torque [N m] the tissue exerts on the
tool, from the F/T sensor at the indenter's attachment, tared at rest, in the
base frame's axes (pressing down on the tissue reads +z).

A ``servo_*`` command holds until the next one: :meth:`PSM.apply`, called by
the driver before every physics step, writes the current set-point into the
joint servos (:class:`~tissuesim.drivers.servo.ArmServo`: the real arm's PID
with the load feed-forward of the measured tool force). ``servo_cp`` keeps
the wrist straight (the shaft through the RCM; only the outer yaw, pitch and
insertion move, as in the thesis's study with the last axes locked) and uses
the position of the transform. ``servo_cf`` commands the joint efforts
``J^T w`` through the position servos (their damping stays on). Set-points
outside the joint limits are refused (:class:`~tissuesim.errors.KinematicsError`).
"""

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from tissuesim.drivers.actuator import Actuator
from tissuesim.errors import KinematicsError, SceneError

if TYPE_CHECKING:
    from tissuesim.session import Session


@dataclass(frozen=True, eq=False)
class JointState:
    """``measured_js``/``setpoint_js``: joint names, positions [rad or m], velocities
    [rad/s or m/s] and efforts [N m or N], in the arm's order."""

    name: tuple[str, ...]
    position: np.ndarray
    velocity: np.ndarray
    effort: np.ndarray


class PSM:
    """The CRTK interface to the arm of a running :class:`~tissuesim.session.Session`.

    Build it in a driver's ``start`` (the arm is at home, at rest).
    """

    def __init__(self, session: "Session"):
        sc = session.scene
        if sc.arm is None or not sc.arm.rcm:
            raise SceneError("the CRTK PSM interface needs the scene's arm to be 'psm'")
        self.session, self.arm, self.model, self.data = session, sc.arm, session.model, session.data
        self.actuator = Actuator.of(session)  # its servos, base transform and contact point
        self.servo = self.actuator.servo
        self.names = tuple(n.split("/")[-1] for n in sc.joint_names())
        m = session.model
        self._dof = np.array([m.jnt_dofadr[m.joint(n).id] for n in sc.joint_names()])
        self._R_bw = self.actuator.R_bw
        self._tcp = session.tcp
        ft = m.site(sc.ft_site).id
        self._ft_site = ft
        fadr, tadr = m.sensor("ft_force").adr[0], m.sensor("ft_torque").adr[0]
        self._f = session.data.sensordata[fadr : fadr + 3]
        self._tau = session.data.sensordata[tadr : tadr + 3]
        self._tare = self._raw_wrench()  # built at rest, at home (a driver's start)
        self.q_setpoint = self.data.qpos[self.servo.qadr].copy()
        self.v_setpoint = np.zeros(self.arm.nq)
        self.effort: np.ndarray | None = None  # servo_cf mode: joint efforts [N m or N]

    # ------------------------------------------------------------------ queries
    def measured_js(self) -> JointState:
        d = self.data
        return JointState(
            self.names,
            d.qpos[self.servo.qadr].copy(),
            d.qvel[self._dof].copy(),
            d.actuator_force[self.servo.act].copy(),
        )

    def setpoint_js(self) -> JointState:
        effort = np.zeros(self.arm.nq) if self.effort is None else self.effort.copy()
        return JointState(self.names, self.q_setpoint.copy(), self.v_setpoint.copy(), effort)

    def measured_cp(self) -> np.ndarray:
        """T_base_tcp (4 x 4) from the simulation's contact-point site."""
        d = self.data
        T = np.eye(4)
        T[:3, :3] = self._R_bw @ d.site_xmat[self._tcp].reshape(3, 3)
        T[:3, 3] = self.actuator.to_base(self.actuator.tip)
        return T

    def setpoint_cp(self) -> np.ndarray:
        """T_base_tcp (4 x 4) of the joint set-point (forward kinematics)."""
        return self.arm.fk(self.q_setpoint)

    def measured_cf(self) -> np.ndarray:
        """Wrench of the tissue on the tool ``(fx, fy, fz, tx, ty, tz)`` [N, N m], base axes,
        tared at rest."""
        return self._raw_wrench() - self._tare

    def _raw_wrench(self) -> np.ndarray:
        R = self.data.site_xmat[self._ft_site].reshape(3, 3)
        # the sensor reads what the tool's side exerts on the indenter: the tissue's push
        # on the tool is its opposite
        return np.concatenate([-(self._R_bw @ R @ self._f), -(self._R_bw @ R @ self._tau)])

    # ----------------------------------------------------------------- commands
    def servo_jp(self, q, v=None) -> None:
        """Joint position set-point [rad, m], optional velocity feed-forward."""
        self.q_setpoint = self.arm.check(q).copy()
        self.v_setpoint = np.zeros(self.arm.nq) if v is None else np.asarray(v, dtype=float)
        self.effort = None

    def servo_cp(self, T_base_tcp, v=None) -> None:
        """Contact point at the position of ``T_base_tcp`` (4 x 4, or a 3-vector [m]),
        wrist straight; optional TCP velocity [m/s] (base axes) as feed-forward."""
        p = np.asarray(T_base_tcp, dtype=float)
        p = p[:3, 3] if p.shape == (4, 4) else p
        q0 = self.q_setpoint.copy()
        q0[3:] = 0.0
        q = self.arm.ik(p, q0, active=(0, 1, 2), restarts=0)
        qdot = np.zeros(self.arm.nq)
        if v is not None:
            J = self.arm.jacobian(q)[:3, :3]
            qdot[:3] = np.linalg.solve(J, np.asarray(v, dtype=float))
        self.servo_jp(q, qdot)

    def servo_cf(self, wrench) -> None:
        """Force and torque [N, N m] the tool applies at the contact point, base axes."""
        w = np.asarray(wrench, dtype=float)
        if w.shape != (6,) or not np.all(np.isfinite(w)):
            raise KinematicsError(f"servo_cf needs 6 finite values, got {w}")
        q = self.data.qpos[self.servo.qadr]
        self.effort = (
            self.arm.jacobian(self.arm.check(np.clip(q, self.arm.lower, self.arm.upper))).T @ w
        )

    def hold(self) -> None:
        """Stay at the current set-point, at rest."""
        self.v_setpoint = np.zeros(self.arm.nq)
        if self.effort is not None:
            self.q_setpoint = np.clip(
                self.data.qpos[self.servo.qadr], self.arm.lower, self.arm.upper
            )
            self.effort = None

    # -------------------------------------------------------------------- apply
    def apply(self) -> None:
        """Write the set-point into the servos for the next physics step."""
        d = self.data
        if self.effort is None:
            self.actuator.set_joints(self.q_setpoint, self.v_setpoint, self.session.tool_force)
        else:
            q = d.qpos[self.servo.qadr]
            d.ctrl[self.servo.act] = q + self.effort / self.servo.kp
