"""A raster of indentations: travel lifted, press to a depth or force target, hold, retract.

Per point, in order: travel to ``lift`` above it (a smoothstep in time), press
at ``rate`` (vertical) until the target depth, or until the low-passed force
reading reaches the target force (or ``max_depth``, which a force target never
passes), hold still for ``hold``, retract to ``lift`` at ``retract_rate``,
then the next point. A force target makes the press reactive, so the step
times cover the longest case and the indenter waits lifted after the last
point.

The kinematic indenter presses vertically. The PSM presses along its tool
shaft, through the remote centre (the thesis's palpation, docs/thesis.md
section 9): per point the joint vector that puts the tip on the surface
point (wrist straight) is solved once; pressing moves only the insertion, so
the tip moves along the shaft line, tilted from the vertical by the RCM's
offset (4 degrees at 6 mm off centre); the target depth and the rate are
vertical. Travel interpolates the lifted joint vectors (the tip's path sags
towards the surface by ``chord^2 / (8 H)``, H = 88.5 mm the RCM's height:
5 um for 2 mm of travel).
"""

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from tissuesim.drivers import Driver
from tissuesim.drivers.actuator import Actuator
from tissuesim.drivers.force_control import FILTER_TAU
from tissuesim.drivers.phases import ScanPhase
from tissuesim.errors import ProtocolError
from tissuesim.sensors import Column, Sensor

if TYPE_CHECKING:
    from tissuesim.scene import Scene
    from tissuesim.session import Session


@dataclass(frozen=True)
class RasterPlan:
    """What to press where, SI.

    Attributes:
        points: surface points (x, y) in the world [m], ``(n, 2)``, in scan order.
        depth: target depth [m], or None for a force target.
        force: target force [N], or None for a depth target.
        rate: pressing rate [m/s] (vertical).
        hold: time held at the target [s].
        lift: height above the surface while travelling [m].
        travel_speed: largest lateral speed [m/s].
        retract_rate: lifting rate [m/s].
        max_depth: a force target's deepest press [m] (a depth target ignores it).
        settle: time held lifted after each travel before pressing [s] (an arm's
            lateral servos ring after a move).
    """

    points: np.ndarray
    depth: float | None = 3e-3
    force: float | None = None
    rate: float = 750e-3 / 60
    hold: float = 0.2
    lift: float = 5e-4
    travel_speed: float = 0.02
    retract_rate: float = 0.05
    max_depth: float = 4e-3
    settle: float = 0.0

    def __post_init__(self) -> None:
        p = np.asarray(self.points, dtype=float)
        if p.ndim != 2 or p.shape[1] != 2 or p.shape[0] < 1 or not np.all(np.isfinite(p)):
            raise ProtocolError("a raster needs one or more finite (x, y) points")
        if (self.depth is None) == (self.force is None):
            raise ProtocolError("a raster presses to a depth or to a force: give one of them")
        target = self.depth if self.depth is not None else self.force
        if not (math.isfinite(target) and target > 0):
            raise ProtocolError(f"the raster's target must be > 0, got {target}")
        for name in ("rate", "travel_speed", "retract_rate", "max_depth", "lift"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ProtocolError(f"raster {name} must be > 0, got {v}")
        for name in ("hold", "settle"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0):
                raise ProtocolError(f"raster {name} must be >= 0 s, got {v}")
        object.__setattr__(self, "points", p)


def site_for_touch(p_touch: np.ndarray, p_rcm: np.ndarray, indenter) -> np.ndarray:
    """Where the contact-point site [m] (world) must be for a sphere on a shaft through
    the remote centre ``p_rcm`` [m] to touch ``p_touch`` [m] with its lowest point.

    The site is the sphere's pole on the tool axis; tilted by ``theta`` the sphere's
    lowest point is ``R (u + z)`` from it (``u`` the shaft direction into the tissue,
    ``z`` up): 0.2 mm sideways at 6 mm off the centre of the PSM's patch, which a stiff
    inclusion's edge feels (5 % of the force). Other probes: the point itself.
    """
    if indenter.kind != "sphere":
        return np.asarray(p_touch, dtype=float)
    site = np.asarray(p_touch, dtype=float).copy()
    up = np.array([0.0, 0.0, 1.0])
    for _ in range(4):  # u depends on the site: a fixed point, converged in 3 steps
        u = (site - p_rcm) / np.linalg.norm(site - p_rcm)
        site = p_touch + indenter.size * (u + up)
    return site


def probe_point(tip: np.ndarray, p_rcm: np.ndarray | None, indenter) -> np.ndarray:
    """The probe's lowest point [m] ``(T, 3)`` for contact-point sites ``tip`` [m] ``(T, 3)``
    (:func:`site_for_touch`'s inverse; the site itself for the kinematic indenter, whose
    shaft is vertical, and for probes other than a sphere)."""
    if p_rcm is None or indenter.kind != "sphere":
        return tip
    u = tip - p_rcm
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    return tip - indenter.size * (u + np.array([0.0, 0.0, 1.0]))


class ScanState(Sensor):
    """Which point the raster is at, its phase, and the commanded shaft coordinate."""

    columns = (
        Column("scan_point", "1", "scan/point", "raster point (travel: the one ahead)"),
        Column("scan_phase", "1", "scan/phase", ScanPhase.legend(ScanPhase.DONE)),
        Column("shaft_cmd_m", "m", "depth/shaft_command", "commanded depth along the shaft"),
    )

    def __init__(self, driver: "RasterDriver"):
        self.driver = driver

    def read(self, session: "Session", out) -> None:
        d = self.driver
        out[0], out[1], out[2] = d.i, d.phase, d.s


class RasterDriver(Driver):
    """Run ``plan`` in ``scene`` at the physics step ``dt`` [s]; ``sensor`` (a
    :class:`~tissuesim.scan.sensor.MeasuredForce`) supplies the force a force target
    reacts to, and is recorded."""

    def __init__(
        self, plan: RasterPlan, scene: "Scene", dt: float, sensor, filter_tau: float = FILTER_TAU
    ):
        self.plan, self.dt, self.sensor = plan, dt, sensor
        self.alpha = 1.0 - math.exp(-dt / filter_tau) if filter_tau else 1.0
        z = np.zeros((plan.points.shape[0], 1))
        points = np.hstack([plan.points, z])  # where the probe touches: world, surface z = 0
        n = points.shape[0]
        self.u = np.tile([0.0, 0.0, -1.0], (n, 1))  # pressing direction (world)
        self.p_surface = points.copy()  # the contact-point site there
        self.actuator = act = Actuator(scene)
        self.arm = scene.arm
        if self.arm is not None:
            if not self.arm.rcm:
                raise ProtocolError("a raster drives 'mocap' or an RCM arm (the PSM)")
            q = act.wrist_straight()
            self.q_surface = np.empty((n, self.arm.nq))
            rcm, ind = act.p_wb, scene.spec.indenter
            for j, p in enumerate(points):
                # pressing along the tilted shaft moves the probe sideways by d tan(theta):
                # aim so that it holds a depth target over the point itself
                site = site_for_touch(p, rcm, ind)
                for _ in range(3 if plan.depth is not None else 0):
                    u = (site - rcm) / np.linalg.norm(site - rcm)
                    site = site_for_touch(p + plan.depth * (u / u[2] * [1, 1, 0]), rcm, ind)
                self.p_surface[j] = site
                q = act.surface_joints(self.p_surface[j], q)
                self.q_surface[j] = q
                self.u[j] = act.shaft_direction(q)  # the insertion moves the tip
        self.cos = -self.u[:, 2]  # along the shaft: d(depth)/ds
        target = plan.depth if plan.depth is not None else plan.max_depth
        self.s_max = target / self.cos  # shaft coordinate of the deepest press
        self.s_lift = plan.lift / self.cos
        self.start_tip = np.array([*scene.spec.patch_center, scene.spec.clearance])
        steps = self._steps_bound(scene)
        self.t = dt * np.arange(steps + 1)

    # ---------------------------------------------------------- timing
    def _travel_time(self, a, b) -> float:
        """[s] a minimum-jerk move's peak speed is 1.875 x its mean: 1.875 d / v, at least
        10 steps; plus the settling time."""
        move = 1.875 * float(np.linalg.norm(b[:2] - a[:2])) / self.plan.travel_speed
        return max(move, 10 * self.dt) + self.plan.settle

    def _steps_bound(self, scene) -> int:
        p, dt = self.plan, self.dt
        total, prev = 0, self.start_tip
        for j in range(self.p_surface.shape[0]):
            total += math.ceil(self._travel_time(prev, self.p_surface[j]) / dt) + 1
            reach = self.s_lift[j] + self.s_max[j]
            total += math.ceil(reach * self.cos[j] / (p.rate * dt)) + 2
            total += math.ceil(p.hold / dt) + 1
            total += math.ceil(reach / (p.retract_rate * dt)) + 2
            prev = self.p_surface[j]
        return total + 1

    # ------------------------------------------------------------ run
    def start(self, session: "Session") -> None:
        self.i, self.phase, self.tau = 0, ScanPhase.TRAVEL, 0.0
        self.f_filt = 0.0
        self.reached_max = np.zeros(self.p_surface.shape[0], dtype=bool)
        self.actuator.bind(session.model, session.data)  # the servo from rest, at home
        if self.arm is None:
            self.from_tip = self.start_tip.copy()
        else:
            self.from_q = self.arm.home.copy()
        self.s = -self.s_lift[0]
        self._p_des = None
        self._actuate(session)

    def command(self, session: "Session", k: int) -> None:
        if self._p_des is not None and k > 1:  # pressing: the tip evaluated last step vs plan
            self.actuator.check_tracking(self._p_des, self.t[k - 1], "the raster")
        self._advance()
        self._actuate(session)

    def _advance(self) -> None:
        p, dt, i = self.plan, self.dt, self.i
        if self.phase == ScanPhase.TRAVEL:
            self.tau += dt
            if self.tau >= self._travel_time(self._from_point(), self.p_surface[i]) - 1e-12:
                self.phase, self.s, self.f_filt = ScanPhase.PRESS, -self.s_lift[i], 0.0
        elif self.phase == ScanPhase.PRESS:
            self.f_filt += (self.sensor.value - self.f_filt) * self.alpha
            if p.force is not None and self.s > 0 and self.f_filt >= p.force:
                self.phase, self.tau = ScanPhase.HOLD, 0.0
            else:
                self.s += p.rate / self.cos[i] * dt
                if self.s >= self.s_max[i]:
                    self.s = self.s_max[i]
                    self.reached_max[i] = p.force is not None
                    self.phase, self.tau = ScanPhase.HOLD, 0.0
        elif self.phase == ScanPhase.HOLD:
            self.tau += dt
            if self.tau >= p.hold - 1e-12:
                self.phase = ScanPhase.RETRACT
        elif self.phase == ScanPhase.RETRACT:
            self.s -= p.retract_rate * dt
            if self.s <= -self.s_lift[i]:
                self.s = -self.s_lift[i]
                if self.arm is None:
                    self.from_tip = self._press_tip()
                else:
                    self.from_q = self._press_q()
                if i + 1 == self.p_surface.shape[0]:
                    self.phase = ScanPhase.DONE
                else:
                    self.i, self.phase, self.tau = i + 1, ScanPhase.TRAVEL, 0.0

    def _from_point(self) -> np.ndarray:
        return self.start_tip if self.i == 0 else self.p_surface[self.i - 1]

    def _press_tip(self) -> np.ndarray:
        return self.p_surface[self.i] + self.s * self.u[self.i]

    def _press_q(self) -> np.ndarray:
        q = self.q_surface[self.i].copy()
        q[self.actuator.insertion] += self.s
        return q

    def _actuate(self, session: "Session") -> None:
        travelling = self.phase == ScanPhase.TRAVEL
        pressing = self.phase in (ScanPhase.PRESS, ScanPhase.HOLD, ScanPhase.RETRACT)
        self._p_des = self._press_tip() if pressing else None
        if travelling:
            T = self._travel_time(self._from_point(), self.p_surface[self.i])
            x = min(self.tau / (T - self.plan.settle), 1.0)
            w = x * x * x * (10.0 + x * (6.0 * x - 15.0))  # minimum jerk: no jump in acceleration
        if self.arm is None:
            if travelling:
                to = self.p_surface[self.i] + self.plan.lift * np.array([0.0, 0.0, 1.0])
                tip = self.from_tip + w * (to - self.from_tip)
            elif pressing:
                tip = self._p_des
            else:
                tip = self.from_tip
            self.actuator.place(tip)
            return
        if travelling:
            to = self.q_surface[self.i].copy()
            to[self.actuator.insertion] -= self.s_lift[self.i]
            q = self.from_q + w * (to - self.from_q)
        elif pressing:
            q = self._press_q()
        else:
            q = self.from_q
        self.actuator.set_joints(q, None, session.tool_force)  # velocity: from the last one

    def sensors(self) -> list[Sensor]:
        return [ScanState(self), self.sensor]
