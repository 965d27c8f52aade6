"""The 1 kHz teleoperation loop: master, device, clutch, both channels and an architecture.

:class:`Teleoperation` runs everything but the slave's physics: each
:meth:`Teleoperation.tick` takes the slave's measurement (after its last
step) and returns the slave's command for its next step. Two slaves drive
it: the MuJoCo PSM (:class:`tissuesim.drivers.teleop.TeleopDriver`, inside a
:class:`~tissuesim.session.Session`) and the lumped one
(:func:`run_lumped`). One tick, in order (see
:mod:`tissuesim.teleop.architectures.base`):

1. the slave's report goes into the backward channel;
2. the master takes the newest slave packet that has arrived and computes
   the normal force; the device renders it (scaled up, saturated, quantised);
3. the master (the operator model, or an external one over UDP) moves for one
   tick under that force; its clutched, scaled-down position goes into the
   forward channel;
4. the slave takes the newest master packet that has arrived and gets its
   depth command.

So without channel delay a command reaches the tissue in the next physics
step and its force is rendered one tick after that. Everything is recorded
in :attr:`Teleoperation.trace`, preallocated (no allocation per tick beyond
the packets).
"""

import time
from dataclasses import dataclass

import numpy as np

from tissuesim.errors import SimulationError
from tissuesim.rheology import ModelParams
from tissuesim.sensors import Column
from tissuesim.teleop.architectures import Architecture
from tissuesim.teleop.channel import Channel
from tissuesim.teleop.device import Device, DeviceSpec
from tissuesim.teleop.limits import Guard, SlaveLimits
from tissuesim.teleop.scaling import Clutch, Scaling
from tissuesim.teleop.slave import LumpedSlave, sensor_reading

PHASES = ("press", "hold", "release", "rest", "done")
"""Phase codes of the recorded ``phase`` column (an external master is always 0)."""

TRACE = tuple(
    Column(name, unit, path, doc)
    for name, unit, path, doc in (
        ("master_travel_m", "m", "teleop/master/travel", "master travel along the pressing axis"),
        ("master_rate_m_s", "m/s", "teleop/master/rate", "master rate along the pressing axis"),
        ("master_x_m", "m", "teleop/master/x", "master sideways x"),
        ("master_y_m", "m", "teleop/master/y", "master sideways y"),
        ("master_request_N", "N", "teleop/force/requested", "push-back asked of the device"),
        ("master_force_N", "N", "teleop/force/master", "push-back the device renders"),
        ("slave_target_m", "m", "teleop/depth/target", "slave depth target from the master"),
        ("slave_command_m", "m", "teleop/depth/command", "slave depth command"),
        ("slave_depth_m", "m", "teleop/depth/slave", "slave contact-point depth measured"),
        ("slave_force_N", "N", "teleop/force/slave", "slave normal force measured (sensor)"),
        ("master_energy_in_J", "J", "teleop/energy/master_in", "into the network, master port"),
        ("master_energy_out_J", "J", "teleop/energy/master_out", "out of the network, master port"),
        ("slave_energy_in_J", "J", "teleop/energy/slave_in", "into the network, slave port"),
        ("slave_energy_out_J", "J", "teleop/energy/slave_out", "out of the network, slave port"),
        ("model_scale", "1", "teleop/model_scale", "stiffness scale of the master's model"),
        ("phase", "1", "teleop/phase", "operator phase (0 press 1 hold 2 release 3 rest 4 done)"),
    )
)
"""The recorded series (SI units in the names; energies at the slave's scale), in CSV order."""


@dataclass(eq=False)
class Trace:
    """The loop's record: ``t`` [s] ``(N + 1,)`` and one array per :data:`TRACE` column;
    index ``k`` holds tick ``k`` (the master after its move, the slave's command for
    step ``k``, the slave measured after step ``k``). ``latency_s``: with timing on, the
    wall time from each master packet to the force rendered from its physics step."""

    t: np.ndarray
    series: dict[str, np.ndarray]
    latency_s: np.ndarray

    def __getitem__(self, name: str) -> np.ndarray:
        return self.series[name]

    @property
    def network_energy(self) -> np.ndarray:
        """[J] absorbed by the teleoperator at every tick (slave scale; negative: it
        generated energy)."""
        s = self.series
        return (
            s["master_energy_in_J"]
            - s["master_energy_out_J"]
            + s["slave_energy_in_J"]
            - s["slave_energy_out_J"]
        )

    def table(self, upto: int | None = None) -> dict[str, np.ndarray]:
        """Columns by name, ``time_s`` first (the CSV), up to sample ``upto``."""
        j = self.t.size if upto is None else upto
        return {"time_s": self.t[:j], **{n: a[:j] for n, a in self.series.items()}}


class Teleoperation:
    """The loop, for ``steps`` ticks of ``dt`` [s].

    Args:
        architecture: how force comes back (direct, model, passive).
        master: the operator model (:class:`~tissuesim.teleop.operator.Operator`) or
            an external master; it has ``travel, x, y`` [m] and ``step(push, fx, fy)``.
        device: the haptic device.
        scaling: motion and force scales.
        forward, backward: the channels, master to slave and back.
        start: the slave's contact point at the master's start: depth [m] (negative:
            above the surface) and sideways x, y [m].
        timing: record the latency of every tick (wall clock).
        limits: where the slave's target may go (:class:`~tissuesim.teleop.limits.Guard`
            cuts every target the master sends, whatever it says; default: the workspace
            box).
    """

    def __init__(
        self,
        architecture: Architecture,
        master,
        device: DeviceSpec,
        scaling: Scaling,
        forward: Channel,
        backward: Channel,
        dt: float,
        steps: int,
        start: tuple[float, float, float] = (0.0, 0.0, 0.0),
        timing: bool = False,
        limits: SlaveLimits | None = None,
    ):
        self.arch, self.master, self.scaling = architecture, master, scaling
        self.guard = Guard(limits if limits is not None else SlaveLimits())
        self.device = Device(device)
        self.forward, self.backward = forward, backward
        self.dt, self.steps, self.timing = dt, steps, timing
        self.clutch = Clutch(scaling, start)
        self.trace = Trace(
            dt * np.arange(steps + 1),
            {c.name: np.zeros(steps + 1) for c in TRACE},
            np.full(steps + 1, np.nan),
        )
        self._cols = [self.trace.series[c.name] for c in TRACE]
        self._depth = start[0]
        self._sideways = (start[1], start[2])
        self._command = start[0]
        self._sent_at = np.zeros(steps + 1)
        self.slave = (start[0], 0.0)  # the slave's last measurement: depth [m], force [N]
        if hasattr(master, "attach"):
            master.attach(self)
        architecture.start(dt, start[0])
        self._record(0, start[0], 0.0, 0.0, 0.0)

    def tick(self, k: int, depth: float, force: float) -> tuple[float, float, float, float]:
        """Tick ``k`` (1..steps) with the slave measured after step ``k - 1``: contact-point
        ``depth`` [m] and normal ``force`` [N] (raw: the sensor's resolution is applied
        here). Returns the slave's command for step ``k``: depth [m], depth rate [m/s],
        sideways x, y [m]."""
        arch, m, dt = self.arch, self.master, self.dt
        force = sensor_reading(force)
        self.slave = (depth, force)
        self.backward.send(k, arch.slave_report(k, depth, force))
        rx = self.backward.receive(k)
        target = self.clutch.target(m.travel, m.x, m.y)
        rate = (target[0] - self._depth) / dt  # over the last tick (backward difference)
        self._depth = target[0]
        normal = arch.master_force(k, target[0], rate, rx)
        if self.timing and rx is not None and rx.k > 1:  # tick 1 reports the rest state
            self.trace.latency_s[rx.k - 1] = time.perf_counter() - self._sent_at[rx.k - 1]
        request = self.scaling.force_scale * normal
        push, fx, fy = self.device.render(request)
        m.step(push, fx, fy)
        target = self.clutch.target(m.travel, m.x, m.y)
        if self.timing:
            self._sent_at[k] = time.perf_counter()
        self.forward.send(k, arch.master_packet(k, *target))
        got = self.forward.receive(k)
        # the slave's guard, whatever the master sent: the box, the depth, the felt force
        cap = self.guard.cap(arch.command, force, dt)
        if got is not None:
            depth_t, x, y = self.guard.target(got.depth, got.x, got.y, cap)
            got = got._replace(depth=depth_t, x=x, y=y)
            self._sideways = (x, y)
        else:  # the target held from before is cut too (e.g. the felt force was reached)
            arch.target = self.guard.held(arch.target, cap)
        command = arch.slave_command(k, got)
        command_rate = (command - self._command) / dt
        self._command = command
        self._record(k, target[0], request, push, rate)
        self.observe(k - 1, depth, force)
        return command, command_rate, self._sideways[0], self._sideways[1]

    def observe(self, k: int, depth: float, force: float) -> None:
        """Record the slave's measurement after step ``k``: ``depth`` [m], ``force`` [N]
        (raw; recorded at the sensor's resolution)."""
        s = self.trace.series
        s["slave_depth_m"][k] = depth
        s["slave_force_N"][k] = sensor_reading(force)

    def finish(self, k: int, depth: float, force: float) -> None:
        """The slave's measurement after step ``k``, the last one run; the trace is cut
        there."""
        self.observe(k, depth, force)
        s = self.trace.series
        if k < self.steps:
            tr = self.trace
            self.trace = Trace(
                tr.t[: k + 1], {n: a[: k + 1] for n, a in s.items()}, tr.latency_s[: k + 1]
            )

    def _record(self, k: int, target: float, request: float, push: float, rate: float) -> None:
        m, a = self.master, self.arch
        c = self._cols
        c[0][k], c[1][k], c[2][k], c[3][k] = m.travel, getattr(m, "rate", 0.0), m.x, m.y
        c[4][k], c[5][k], c[6][k], c[7][k] = request, push, target, a.command
        mp, sp = a.master_port, a.slave_port
        c[10][k], c[11][k], c[12][k], c[13][k] = mp.e_in, mp.e_out, sp.e_in, sp.e_out
        c[14][k] = getattr(a, "scale", 1.0)
        phase = getattr(m, "phase", "press")
        c[15][k] = PHASES.index(phase) if phase in PHASES else 0


def run_lumped(loop: Teleoperation, tissue: ModelParams, stop_when_done: bool = True) -> Trace:
    """Run ``loop`` on the lumped slave (the PSM's shaft axis on one element of lumped
    ``tissue``); returns the trace (cut at the tick the operator finished, if it did).

    Raises:
        SimulationError: the slave's state became non-finite.
    """
    slave = LumpedSlave(tissue, loop.dt, loop.clutch.target(0.0)[0])
    k = 0
    for k in range(1, loop.steps + 1):
        cmd, rate, _, _ = loop.tick(k, slave.depth, slave.force)
        slave.command(cmd, rate)
        slave.step()
        if not (np.isfinite(slave.depth) and np.isfinite(slave.force)):
            raise SimulationError(f"the lumped slave diverged at t = {k * loop.dt:.4g} s")
        if stop_when_done and getattr(loop.master, "done", False):
            break
    loop.finish(k, slave.depth, slave.force)
    return loop.trace
