"""The indenter's actuator: the mocap body or the arm's joint servos, behind one object.

Every driver, the CRTK interface and the Gymnasium environment move the
indenter's contact point (the TCP) through an :class:`Actuator`. It knows

- whether the indenter is the kinematic one (a mocap body, placed
  ``indenter.length`` above its contact point) or held by an arm (joint
  position servos, :class:`~tissuesim.drivers.servo.ArmServo`);
- the base transform between the world and the arm's base frame (for the
  PSM: its remote centre of motion);
- the tool shaft of an RCM arm: the joints that move the tool through the
  remote centre (the wrist stays straight), the insertion moving the tip
  along the shaft line;
- the tracking check: a contact point off its command by more than
  ``tolerance`` is an error, not a result.

Build it with :meth:`Actuator.of` in a driver's ``start`` (the servo's
integral and memory start from rest); what can be planned before a run (IK,
plans, the shaft's direction) needs only :class:`Actuator` ``(scene)``, and
:meth:`Actuator.bind` attaches it to a compiled model's data.
"""

import math
from typing import TYPE_CHECKING

import mujoco
import numpy as np
import pinocchio as pin

from tissuesim.arm.kinematics import Trajectory
from tissuesim.drivers.servo import ArmServo
from tissuesim.errors import SceneError, SimulationError

if TYPE_CHECKING:
    from tissuesim.scene import Scene
    from tissuesim.session import Session

TRACKING_TOLERANCE = 5e-4
"""[m] largest distance of the contact point from its command before the run fails: an arm
that cannot follow (a servo at its force limit, a stall) is an error, not a result.
The PSM tracks a 750 mm/min palpation within 0.06 mm on the stiffest default tissue."""

_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


class Actuator:
    """What moves the contact point of ``scene``'s indenter (module doc). SI throughout.

    Attributes:
        scene: the composed scene.
        arm: the arm's kinematics (TCP at the contact point), or None for the kinematic
            indenter.
        tolerance: [m] of :meth:`check_tracking`.
        R_wb, p_wb: the arm base's orientation and position [m] in the world
            (``p_world = R_wb p_base + p_wb``; the identity and the origin without an arm).
        R_bw: ``R_wb`` transposed (world axes to base axes).
        shaft_joints: indices (in q) of the joints an RCM arm moves the tool through its
            remote centre with, the insertion last; ``()`` otherwise.
        insertion: index of the insertion (RCM arms), else None.
        shaft: joint vector of the insertion alone, ``(nq,)`` (RCM arms), else None:
            ``q + s * shaft`` moves the tip ``s`` [m] along the shaft line.
        offset: [m] the mocap body's height above its contact point (the indenter's length).
        tip: after :meth:`bind`, the contact point in the world [m], a live view of
            MuJoCo's site (valid after each ``mj_step``/``mj_kinematics``).
        mocap: after :meth:`bind`, the mocap body's position [m], a live view of
            ``data.mocap_pos[0]`` (the kinematic indenter only).
        servo: after :meth:`bind`, the arm's joint servos (None without an arm).
        dt: after :meth:`bind`, the physics step [s] (``model.opt.timestep``).
    """

    def __init__(self, scene: "Scene", tolerance: float = TRACKING_TOLERANCE):
        self.scene, self.arm, self.tolerance = scene, scene.arm, tolerance
        T = scene.T_world_base
        self.R_wb, self.p_wb = T[:3, :3], T[:3, 3]
        self.R_bw = self.R_wb.T
        self.offset = scene.spec.indenter.length  # the mocap body sits above the contact point
        self.shaft_joints: tuple[int, ...] = ()
        self.insertion: int | None = None
        self.shaft: np.ndarray | None = None
        if self.arm is not None and self.arm.rcm:
            self.shaft_joints = self.arm.shaft_indices
            self.insertion = self.shaft_joints[-1]
            self.shaft = np.zeros(self.arm.nq)
            self.shaft[self.insertion] = 1.0
            j = self.shaft_joints  # a slice where it can be (the PSM's 0..2): no fancy indexing
            contiguous = list(j) == list(range(j[0], j[-1] + 1))
            self._moving = slice(j[0], j[-1] + 1) if contiguous else np.array(j)
        self.servo: ArmServo | None = None

    @classmethod
    def of(cls, session: "Session", tolerance: float = TRACKING_TOLERANCE) -> "Actuator":
        """The actuator of ``session``'s indenter, bound to its model and data."""
        return cls(session.scene, tolerance).bind(session.model, session.data)

    def bind(self, model: mujoco.MjModel, data: mujoco.MjData) -> "Actuator":
        """Attach to ``model``'s ``data`` (the scene compiled): the mocap handle or fresh
        servos (integral and memory from rest, the last set-point at home). Returns self."""
        self.model, self.data = model, data
        site = model.site(self.scene.tcp_site).id
        self.tip = data.site_xpos[site]
        self._xmat = data.site_xmat[site]
        self.dt = float(model.opt.timestep)
        if self.arm is None:
            self.mocap = data.mocap_pos[0]
        else:
            self.servo = ArmServo(self.scene, model)
            self._q_last = np.asarray(self.arm.home, dtype=float).copy()
        return self

    # ------------------------------------------------------------ frames
    def to_base(self, p_world) -> np.ndarray:
        """World point(s) [m], ``(3,)`` or ``(N, 3)``, in the arm's base frame."""
        p = np.asarray(p_world, dtype=float)
        if p.ndim == 1:
            return self.R_bw @ (p - self.p_wb)
        return (p - self.p_wb) @ self.R_wb

    def depth(self) -> float:
        """[m] the contact point's depth below the undeformed surface (world z = 0)."""
        return -float(self.tip[2])

    def axis(self) -> tuple[float, float, float]:
        """The tool's axis in the world (unit, into the tissue) at the current
        configuration: straight down for the kinematic indenter."""
        if self.arm is None:
            return (0.0, 0.0, -1.0)
        R = self._xmat  # row-major: column 2 is the indenter's +z, its pressing direction
        return (float(R[2]), float(R[5]), float(R[8]))

    # -------------------------------------------------------- kinematics
    def _rcm(self) -> None:
        if self.insertion is None:
            raise SceneError("this needs the indenter on an RCM arm (the PSM)")

    def wrist_straight(self, q=None) -> np.ndarray:
        """``q`` (default home) with the joints outside the shaft at 0: the shaft through
        the remote centre."""
        self._rcm()
        q = np.array(self.arm.home if q is None else q, dtype=float)
        q[np.setdiff1d(np.arange(self.arm.nq), self.shaft_joints)] = 0.0
        return q

    def surface_joints(self, p_world, q0=None) -> np.ndarray:
        """The joint vector putting the contact point at ``p_world`` [m] with the wrist
        straight (IK on the shaft joints from ``q0``, default home with the wrist straight)."""
        q0 = self.wrist_straight() if q0 is None else q0
        return self.arm.ik(self.to_base(p_world), q0, active=self.shaft_joints)

    def shaft_direction(self, q) -> np.ndarray:
        """The world direction (unit) the insertion moves the tip in at ``q``."""
        self._rcm()
        return self.R_wb @ self.arm.jacobian(q)[:3, self.insertion]

    def plan(self, t: np.ndarray, p_world: np.ndarray) -> tuple[Trajectory, np.ndarray]:
        """The arm's joint plan putting the contact point on ``p_world`` [m] ``(N, 3)`` at
        times ``t`` [s] (:meth:`~tissuesim.arm.kinematics.Arm.plan_tcp`), and its joint
        velocities (central differences)."""
        plan = self.arm.plan_tcp(t, self.to_base(p_world))
        return plan, np.gradient(plan.q, t, axis=0)

    # ---------------------------------------------------------- commands
    def place(self, p_world) -> None:
        """The kinematic indenter's contact point at ``p_world`` [m] (it goes exactly there)."""
        m = self.mocap
        m[0], m[1], m[2] = p_world[0], p_world[1], p_world[2] + self.offset

    def rest_at(self, q: np.ndarray) -> None:
        """The arm at rest at ``q`` (joints and servo set-points), before a run's first step."""
        self.data.qpos[self.servo.qadr] = q
        self.data.ctrl[self.servo.act] = q

    def set_joints(self, q: np.ndarray, qdot: np.ndarray | None = None, f_tool: float = 0.0):
        """Joint set-point ``q`` with velocity feed-forward ``qdot`` (default: the backward
        difference from the last set-point) and the load feed-forward of the tool force
        ``f_tool`` [N] (:class:`ArmServo`). ``q`` is kept, not copied: do not change it."""
        if qdot is None:
            qdot = (q - self._q_last) / self.dt
        self._q_last = q
        self.servo.command(self.data, q, qdot, f_tool)

    def command(self, p_world, f_tool: float = 0.0) -> None:
        """The contact point towards ``p_world`` [m] for the next physics step: the mocap
        goes there; an RCM arm takes one Newton step of IK from its last set-point (a
        target moving a few micrometres per step), wrist straight, within its joint
        limits, velocity feed-forward by backward difference (:meth:`set_joints`)."""
        if self.arm is None:
            self.place(p_world)
            return
        self._rcm()
        arm, j = self.arm, self._moving
        q = self._q_last.copy()
        # Pinocchio directly: Arm.fk/jacobian re-check the limits on every call
        pin.computeJointJacobians(arm.model, arm.data, q)
        pin.updateFramePlacement(arm.model, arm.data, arm.tcp_id)
        J = pin.getFrameJacobian(arm.model, arm.data, arm.tcp_id, _LWA)[:3, j]
        e = self.to_base(p_world) - arm.data.oMf[arm.tcp_id].translation
        q[j] += np.linalg.solve(J, e)
        self.set_joints(np.minimum(np.maximum(q, arm.lower), arm.upper), None, f_tool)

    def check_tracking(self, p_world, t: float, what: str = "its plan") -> None:
        """Raise :class:`SimulationError` if the contact point is more than ``tolerance``
        from ``p_world`` [m] (the command it was evaluated against, at time ``t`` [s])."""
        miss = math.dist(self.tip, p_world)
        if miss > self.tolerance:
            raise SimulationError(
                f"the arm cannot follow {what}: contact point {miss * 1e3:.3g} mm off "
                f"at t = {t:.4g} s (tolerance {self.tolerance * 1e3:g} mm; "
                "a joint at its force limit?)"
            )
