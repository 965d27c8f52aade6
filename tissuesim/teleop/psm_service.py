"""The PSM served over the UDP bridge (``tissuesim serve``): CRTK commands from an external
process applied to the session's PSM, its state sent back every tick.

:class:`PSMBridge` is the controller of a :class:`~tissuesim.drivers.teleop.CRTKDriver`:
each tick it takes the newest acceptable command from the
:class:`~tissuesim.teleop.bridge.Bridge` (``servo_cp``, ``servo_jp``, ``servo_cf``,
``hold``), moves its set-point towards it at what the arm can follow, holds on a watchdog
halt or when the contact point leaves the workspace box, and sends the state packet
(``measured_cp``, ``measured_cf``, ``measured_js``).
"""

from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from tissuesim.teleop.limits import Guard, SlaveLimits, step_towards
from tissuesim.teleop.pacer import Pacer
from tissuesim.teleop.packets import FLAG_LIMITED, Command

if TYPE_CHECKING:
    from tissuesim.teleop.bridge import Bridge


class Reading(NamedTuple):
    """One tick's read-outs of the PSM, each read once and shared by the checks, the state
    packet and a wire format that says more (the CRTK queries of :class:`~tissuesim.teleop.
    crtk.PSM`)."""

    js: object  # measured_js
    cp: np.ndarray  # measured_cp, 4 x 4
    cf: np.ndarray  # measured_cf [N, N m]
    psm: object

    def measured_js(self):
        return self.js

    def measured_cp(self) -> np.ndarray:
        return self.cp

    def measured_cf(self) -> np.ndarray:
        return self.cf

    def setpoint_js(self):
        return self.psm.setpoint_js()


class PSMBridge:
    """Serve a session's PSM over ``bridge`` (the controller of a
    :class:`~tissuesim.drivers.teleop.CRTKDriver`).

    Besides the checks of every command, the set-point of servo_cp and servo_jp goes deeper
    only as the teleoperation's slave does (:class:`~tissuesim.teleop.limits.Guard`, counted
    in :attr:`guard`): never below the box's floor (the tissue's measured depth, for
    ``tissuesim serve``), slowing down over the last millimetre before it so that the arm
    stops there rather than running past it, and no deeper while the tool measures the
    servo_cf force limit (:attr:`~tissuesim.teleop.bridge.BridgeLimits.force`)."""

    def __init__(self, bridge: "Bridge"):
        self.bridge, self.limits = bridge, bridge.limits
        lim = self.limits
        hx, hy, below, above = lim.box
        self.guard = Guard(
            SlaveLimits(
                depth=below, above=above, lateral=min(hx, hy), force=lim.force, speed=lim.tip_speed
            )
        )
        self.psm = None
        self.mode = "hold"
        self.halts: list[float] = []  # simulation times of watchdog halts [s]

    def start(self, psm) -> None:
        self.psm = psm
        sc = psm.session.scene
        lim = self.limits
        cx, cy = sc.spec.patch_center
        hx, hy, below, above = lim.box
        self._lo = np.array([cx - hx, cy - hy, -below])
        self._hi = np.array([cx + hx, cy + hy, above])
        self._R_wb, self._p_wb = psm.actuator.R_wb, psm.actuator.p_wb  # base -> world
        self.dt = psm.session.timestep
        self.pacer = Pacer(self.dt, lim.realtime)
        self.p = psm.measured_cp()[:3, 3]  # the applied Cartesian set-point [m] (base)
        self.p_goal = self.p.copy()
        self.q_goal = psm.q_setpoint.copy()
        self.q = psm.q_setpoint.copy()
        self.w = np.zeros(6)  # the applied wrench
        self.w_goal = np.zeros(6)

    def _depth(self, p_base: np.ndarray) -> float:
        """[m] below the undeformed surface (world z = 0) of a contact point (base frame)."""
        return -float(self._R_wb[2] @ p_base + self._p_wb[2])

    def _cap(self, p_base: np.ndarray):
        """The guard's deepest depth this tick, the set-point at ``p_base`` (base frame)."""
        return self.guard.cap(self._depth(p_base), self.psm.session.tool_force, self.dt)

    def _limited(self) -> None:
        self.bridge.counts["rate_limited"] += 1
        self.bridge.flags |= FLAG_LIMITED

    def _in_box_base(self, p_base: np.ndarray) -> bool:
        p = self._R_wb @ p_base + self._p_wb
        return bool(np.all(p >= self._lo) and np.all(p <= self._hi))

    def in_range(self, cmd: Command) -> bool:
        v = np.array(cmd.values)
        if np.any(np.abs(v) > 1e3):  # no command is near a kilometre or kilonewton
            return False
        lim, arm = self.limits, self.psm.arm
        if cmd.kind == "servo_cp":
            return self._in_box_base(v[:3]) and not np.any(v[3:])
        if cmd.kind == "servo_jp":
            if np.any(v < arm.lower) or np.any(v > arm.upper):
                return False
            return self._in_box_base(arm.fk(v)[:3, 3])
        if cmd.kind == "servo_cf":
            return bool(np.linalg.norm(v[:3]) <= lim.force and np.linalg.norm(v[3:]) <= lim.torque)
        return cmd.kind == "hold"

    def __call__(self, psm, k: int) -> None:
        b = self.bridge
        cmd = b.receive(self.in_range)
        if cmd is not None:
            self._accept(cmd)
        if b.check_watchdog():
            if self.mode != "halted":
                self.halts.append(k * self.dt)
                self._hold_here()
                self.mode = "halted"
        else:
            self._drive(psm)
        now = Reading(psm.measured_js(), psm.measured_cp(), psm.measured_cf(), psm)
        tip = now.cp[:3, 3]
        if not self._in_box_base(tip) and self.mode not in ("hold", "halted"):
            b.counts["workspace_halts"] += 1
            self._hold_here()
        b.send(k * self.dt, tip, now.cf[:3], now.js.position, psm=now)
        self.pacer.wait(k)

    def _accept(self, cmd: Command) -> None:
        v = np.array(cmd.values)
        self.bridge.ack = cmd.seq
        if cmd.kind == "servo_cp":
            if self.mode != "servo_cp":
                self.p = self.psm.setpoint_cp()[:3, 3]
            self.p_goal, self.mode = v[:3], "servo_cp"
        elif cmd.kind == "servo_jp":
            if self.mode != "servo_jp":
                self.q = self.psm.q_setpoint.copy()
            self.q_goal, self.mode = v, "servo_jp"
        elif cmd.kind == "servo_cf":
            if self.mode != "servo_cf":
                self.w = np.zeros(6)
            self.w_goal, self.mode = v, "servo_cf"
        else:
            self._hold_here()

    def _hold_here(self) -> None:
        self.psm.hold()
        self.mode = "hold"

    def _drive(self, psm) -> None:
        lim, dt = self.limits, self.dt
        if self.mode == "servo_cp":
            step = self.p_goal - self.p
            dist = float(np.linalg.norm(step))
            reach = lim.tip_speed * dt
            if dist > reach:
                step *= reach / dist
                self._limited()
            p = self.p + step
            deepest = self.guard.held(self._depth(p), self._cap(self.p))
            if deepest < self._depth(p):  # up along world z, to the guard's depth
                p = p + self._R_wb[2] * (self._depth(p) - deepest)
                self.bridge.flags |= FLAG_LIMITED
            step, self.p = p - self.p, p
            psm.servo_cp(self.p, step / dt)
        elif self.mode == "servo_jp":
            limit = np.array(lim.joint_speed) * dt
            q = step_towards(self.q, self.q_goal, limit)
            if np.any(q != self.q_goal):
                self._limited()
            q = self._guarded(psm, q)
            if not self._in_box_base(psm.arm.fk(q)[:3, 3]):
                self.bridge.counts["workspace_halts"] += 1
                self._hold_here()
                return
            psm.servo_jp(q, (q - self.q) / dt)
            self.q = q
        elif self.mode == "servo_cf":
            limit = np.full(6, lim.force_rate * dt)
            limit[3:] = lim.force_rate * dt * lim.torque / lim.force
            self.w = step_towards(self.w, self.w_goal, limit)
            psm.servo_cf(self.w)

    def _guarded(self, psm, q: np.ndarray) -> np.ndarray:
        """The joint step from the set-point towards ``q`` shortened to the guard's depth
        (linearly in the joints; if the arm's curvature still takes it deeper, no step)."""
        p0 = psm.arm.fk(self.q)[:3, 3]
        d0, d1 = self._depth(p0), self._depth(psm.arm.fk(q)[:3, 3])
        deepest = self.guard.held(d1, self._cap(p0))
        if d1 <= deepest:
            return q
        self.bridge.flags |= FLAG_LIMITED
        q = self.q + (q - self.q) * max(0.0, (deepest - d0) / (d1 - d0))
        return q if self._depth(psm.arm.fk(q)[:3, 3]) <= deepest + 1e-12 else self.q.copy()
