"""An external master over the UDP bridge (``tissuesim teleop --operator udp``): ``master``
packets give the handle's position, the simulator runs the teleoperation (scaling,
channel, architecture, slave) and sends back the force to render."""

from typing import TYPE_CHECKING

import numpy as np

from tissuesim.teleop.device import DeviceSpec
from tissuesim.teleop.limits import step_towards
from tissuesim.teleop.pacer import Pacer
from tissuesim.teleop.packets import FLAG_LIMITED, Command

if TYPE_CHECKING:
    from tissuesim.teleop.bridge import Bridge


class UDPMaster:
    """An external master over ``bridge``: ``master`` packets give the handle's position
    (master frame, from its start; pressing along -z); each tick the force to render goes
    back. Same attributes as the operator model (``travel``, ``rate``, ``x``, ``y``,
    ``phase``, ``done``, :meth:`step`). On a watchdog halt the handle is held where it
    was, so the slave holds too; the state packets say ``halted`` until the client
    resumes (any new sequence), and the handle then moves to its new position at the
    handle's speed limit. Whatever the packets say, the slave's target is cut by the
    loop's :class:`~tissuesim.teleop.limits.Guard` (the workspace box, the tissue's
    measured depth, the felt-force limit)."""

    phase = "press"
    done = False
    has_phases = False  # its hold is read from the trace (tissuesim.teleop.stability)

    def __init__(self, bridge: "Bridge", device: DeviceSpec, dt: float):
        self.bridge, self.device, self.dt = bridge, device, dt
        self.limits = bridge.limits
        self.travel = self.rate = self.x = self.y = 0.0
        self._goal = np.zeros(3)  # the newest handle position [m]
        self._pos = np.zeros(3)
        self.pacer = Pacer(dt, bridge.limits.realtime)
        self.k = 0
        self.loop = None
        self.halts: list[float] = []  # simulation times of watchdog halts [s]
        self._cuts = 0

    def attach(self, loop) -> None:
        """The loop it masters (for the slave's state in the state packets)."""
        self.loop = loop

    def in_range(self, cmd: Command) -> bool:
        v, t = cmd.values, self.device.travel  # plain floats: this runs for every datagram
        return (
            cmd.kind == "master"
            and abs(v[0]) <= t
            and abs(v[1]) <= t
            and abs(v[2]) <= t
            and not (v[3] or v[4] or v[5])
        )

    def step(self, push: float, fx: float = 0.0, fy: float = 0.0) -> None:
        self.k += 1
        b = self.bridge
        cmd = b.receive(self.in_range)
        if cmd is not None:
            b.ack = cmd.seq
            self._goal = np.array(cmd.values[:3])
        was = b.halted
        if b.check_watchdog():
            if not was:
                self.halts.append(self.k * self.dt)
            self._goal = self._pos.copy()
        limit = np.full(3, self.limits.master_speed * self.dt)
        pos = step_towards(self._pos, self._goal, limit)
        if np.any(pos != self._goal):
            b.counts["rate_limited"] += 1
            b.flags |= FLAG_LIMITED
        if self.loop is not None:  # the slave's guard cut a target (the tick before)
            cuts = sum(self.loop.guard.counts.values())
            if cuts != self._cuts:
                self._cuts = cuts
                b.flags |= FLAG_LIMITED
        if not self.device.lateral:
            pos[0] = pos[1] = 0.0
        old = -self._pos[2]
        self._pos = pos
        self.travel, self.x, self.y = -pos[2], pos[0], pos[1]
        self.rate = (self.travel - old) / self.dt
        depth, force = self.loop.slave if self.loop is not None else (0.0, 0.0)
        b.send(self.k * self.dt, (0.0, 0.0, -depth), (0.0, 0.0, force), (0.0,) * 6, (fx, fy, push))
        self.pacer.wait(self.k)
