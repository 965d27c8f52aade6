"""A UDP bridge at 1 kHz: an external process drives the simulated PSM and receives its force.

Two services on one socket machinery (:class:`Bridge`), in one of two wire formats: the
binary packets of :mod:`tissuesim.teleop.packets` or the dVRK socket streamer's JSON with
CRTK names (:mod:`tissuesim.teleop.streamer`):

- :class:`PSMBridge` (a controller for :class:`~tissuesim.drivers.teleop.CRTKDriver`):
  ``servo_cp``, ``servo_jp``, ``servo_cf`` and ``hold`` commands applied to the
  PSM through its CRTK interface; every tick a state packet goes back
  (``measured_cp``, ``measured_cf``, ``measured_js``);
- :class:`UDPMaster` (a master for :class:`~tissuesim.teleop.loop.Teleoperation`):
  ``master`` commands give the master handle's position; the simulator runs the
  teleoperation (scaling, channel, architecture, slave) and sends back the force
  to render.

Every datagram is treated as hostile. What the bridge trusts: nothing but a
datagram that passes every check, from the one peer it is paired with. The
checks, each counted by name in :attr:`Bridge.counts` when it refuses:

1. ``foreign``: once paired, a datagram from any other address while following (the
   first valid packet pairs; while halted any valid packet may take over, so a
   restarted client can);
2. ``oversized`` (longer than the format's largest command; cut at
   :data:`~tissuesim.teleop.packets.MAX_DATAGRAM` bytes), ``size``, ``malformed``,
   ``non_finite``, and in JSON ``unknown_command`` and ``shape``: the packet itself;
3. ``out_of_range``: values the arm must not be sent to (:class:`BridgeLimits`:
   the contact point outside the workspace box, a joint outside its limits, a
   force or torque above its limit, a master position outside the device's
   travel, a kind this service does not serve);
4. ``stale`` and ``jump``: the sequence number (:func:`seq_ahead`, serial-number
   arithmetic modulo 2^32, so the sequence may wrap): ``stale`` when it is not ahead of
   the last accepted one (duplicates, reordering, replays), ``jump`` when it is ahead by
   more than :data:`SEQ_WINDOW`. So that no single packet can lock a client out,
   :data:`RESYNC` packets in a row refused for their sequence alone, each ahead of the
   one before by 1..:data:`SEQ_WINDOW`, restart the sequence at the last of them
   (``resynced``). After a halt (and before pairing) any sequence number starts anew.
   A format without sequence numbers (the dVRK's JSON) is taken in arrival order: each
   accepted datagram gets the next number, so these rules never refuse it.

Bounded work per tick: at most :attr:`BridgeLimits.read_limit` datagrams are judged
per tick; up to :attr:`BridgeLimits.drop_limit` more waiting are read and dropped
unjudged (``dropped``), and the socket's receive buffer is kept small
(:attr:`BridgeLimits.receive_buffer`) so that the kernel drops the rest of a flood
before it queues up behind the newest packets.

Accepted commands never jump: each tick the set-point moves towards the newest
one by at most what the arm can follow (tip speed, joint speeds, force rate,
master speed); a command so limited is counted as ``rate_limited``. Several
valid packets in one tick: the newest is used, the others count as
``superseded``. The watchdog: when no valid packet has arrived for
``watchdog`` seconds (wall clock), the arm holds where its set-point is
(``watchdog_halts``) until valid packets come again (``resumed``); the state packets
keep going to the peer and say ``halted``. A contact point that leaves the
workspace box (e.g. under a force command) holds the arm too (``workspace_halts``).
The socket is bound to 127.0.0.1 unless told otherwise.
"""

import math
import socket
import time
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from tissuesim.errors import ParameterError
from tissuesim.teleop.device import DeviceSpec
from tissuesim.teleop.limits import WORKSPACE_BOX, Guard, SlaveLimits
from tissuesim.teleop.packets import (
    FLAG_DROPPED,
    FLAG_LIMITED,
    MAX_DATAGRAM,
    BinaryFormat,
    Command,
    State,
    decode_state,
    encode_command,
)

REASONS = (
    "foreign",
    "oversized",
    "size",
    "malformed",
    "unknown_command",
    "shape",
    "non_finite",
    "out_of_range",
    "stale",
    "jump",
)
"""Why a datagram is refused (each counted)."""

SEQ_MODULUS = 2**32
"""Sequence numbers are uint32 and wrap."""

SEQ_WINDOW = 1024
"""Largest step ahead a sequence number may take [packets]: over a second of a 1 kHz stream,
more than any loss the watchdog lets pass unhalted at its default; a random 32-bit number
lands inside it once in four million."""

RESYNC = 3
"""Packets in a row refused for their sequence alone, each ahead of the one before, that
restart the sequence: a client shut out by one hostile packet is back after three of its own
(3 ms at 1 kHz, well inside the watchdog)."""


def seq_ahead(seq: int, last: int) -> int:
    """How far ``seq`` is ahead of ``last`` in serial-number arithmetic (RFC 1982) modulo
    2^32: 1 .. 2^31 - 1 ahead, 0 the same, negative behind."""
    d = (seq - last) % SEQ_MODULUS
    return d if d < SEQ_MODULUS // 2 else d - SEQ_MODULUS


@dataclass(frozen=True)
class BridgeLimits:
    """What the bridge lets a client do, SI.

    Attributes:
        host, port: where it listens (port 0: any free port).
        watchdog: silence [s] after which the arm holds (50 ticks: our choice).
        tip_speed: largest contact-point speed [m/s] (50 mm/s, the study's step-like
            loading, thesis section 6.3.2).
        joint_speed: largest speed per joint [rad/s, rad/s, m/s, rad/s, rad/s, rad/s]
            (estimates, an order below what the dVRK's arm can do).
        force, torque: largest servo_cf force [N] and torque [N m] (the insertion's
            effort limit is 9.878 N, docs/psm.md: half of it).
        force_rate: largest change of the commanded force [N/s].
        box: half-sides of the workspace box around the patch centre x, y [m], and
            how deep below and high above the surface it reaches [m]
            (:data:`~tissuesim.teleop.limits.WORKSPACE_BOX`; a service for one tissue
            should set the depth to its measured one).
        master_speed: largest speed of an external master's handle [m/s].
        realtime: pace the loop to the wall clock (one tick per ``dt``).
        read_limit: datagrams judged per tick at most (a 1 kHz client sends one; the
            rest of a flood is not worth the tick).
        drop_limit: datagrams read and dropped unjudged per tick at most, beyond
            ``read_limit``.
        receive_buffer: the socket's receive buffer [bytes] (the kernel doubles it); what
            does not fit is dropped by the kernel.
    """

    host: str = "127.0.0.1"
    port: int = 0
    watchdog: float = 0.05
    tip_speed: float = 0.05
    joint_speed: tuple[float, ...] = (0.5, 0.5, 0.05, 1.0, 1.0, 1.0)
    force: float = 5.0
    torque: float = 0.05
    force_rate: float = 50.0
    box: tuple[float, float, float, float] = WORKSPACE_BOX
    master_speed: float = 2.0
    realtime: bool = True
    read_limit: int = 32
    drop_limit: int = 256
    receive_buffer: int = 32768

    def __post_init__(self) -> None:
        if not 0 <= self.port <= 65535:
            raise ParameterError("port", f"must be 0..65535, got {self.port}")
        if not (math.isfinite(self.watchdog) and 0.002 <= self.watchdog <= 10.0):
            raise ParameterError("watchdog", f"must be 2 ms .. 10 s, got {self.watchdog} s")
        values = (
            self.tip_speed,
            *self.joint_speed,
            self.force,
            self.torque,
            self.force_rate,
            *self.box,
            self.master_speed,
        )
        if not all(math.isfinite(v) and v > 0 for v in values) or len(self.joint_speed) != 6:
            raise ParameterError("limits", "bridge limits must be finite and > 0 (6 joint speeds)")
        for name in ("read_limit", "drop_limit", "receive_buffer"):
            value = getattr(self, name)
            if not (isinstance(value, int) and 1 <= value <= 2**24):
                raise ParameterError(name, f"must be an integer 1..2^24, got {value!r}")


class Bridge:
    """The socket, its peer, the checks, the counters and the watchdog clock.

    Args:
        limits: where to listen, the watchdog, the work per tick.
        clock: seconds, monotonic (injectable for tests).
        wire: the wire format (default :class:`~tissuesim.teleop.packets.BinaryFormat`;
            :func:`tissuesim.teleop.streamer.wire_format` makes either by name).
    """

    def __init__(
        self,
        limits: BridgeLimits = BridgeLimits(),
        clock: Callable[[], float] = time.monotonic,
        wire=None,
    ):
        self.limits, self.clock = limits, clock
        self.wire = BinaryFormat() if wire is None else wire
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            # a small queue: a flood beyond it is the kernel's to drop, not the tick's to read
            self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, limits.receive_buffer)
            self.sock.bind((limits.host, limits.port))
        except OSError as exc:
            self.sock.close()
            raise ParameterError(
                "port", f"cannot bind {limits.host}:{limits.port} ({exc})"
            ) from None
        self.sock.setblocking(False)
        self.address = self.sock.getsockname()
        self.counts: Counter = Counter()
        self.peer = None  # the paired client's address: commands from it, state to it
        self.last_seq: int | None = None  # None: the next valid packet starts a sequence
        self.last_valid: float | None = None  # clock time of the last accepted packet
        self.halted = False
        self.seq = 0
        self.ack = 0
        self.flags = 0  # of the next state packet (FLAG_LIMITED is the service's to set)
        self.trips: list[tuple[float, float]] = []  # (silence at the check before, at the trip)
        self._silence = 0.0
        self._chain: tuple[int, int] | None = None  # (seq, length) refused for sequence alone
        self._buf = bytearray(MAX_DATAGRAM)

    # ------------------------------------------------------------------ input
    def receive(self, in_range: Callable[[Command], bool]) -> Command | None:
        """Read what waits, within the tick's budget; the newest acceptable command (None:
        none arrived). ``in_range(command)`` is the service's range check. Never raises."""
        newest = None
        sock, buf, lim = self.sock, self._buf, self.limits
        for _ in range(lim.read_limit):
            try:
                n, addr = sock.recvfrom_into(buf)
            except (BlockingIOError, InterruptedError):
                break
            except OSError:  # e.g. an ICMP error from an earlier send: not a packet
                self.counts["socket_errors"] += 1
                break
            self.counts["received"] += 1
            cmd = self._judge(n, addr, in_range)
            if cmd is None:
                continue
            if newest is not None:
                self.counts["superseded"] += 1
            newest = cmd
        else:  # the budget is spent: what still waits is dropped unjudged, up to a bound
            dropped = 0
            for _ in range(lim.drop_limit):
                try:
                    sock.recv_into(buf)
                except (BlockingIOError, InterruptedError):
                    break
                except OSError:
                    self.counts["socket_errors"] += 1
                    break
                dropped += 1
            if dropped:
                self.counts["received"] += dropped
                self.counts["dropped"] += dropped
                self.flags |= FLAG_DROPPED
        if newest is not None:
            self.counts["accepted"] += 1
        return newest

    def _judge(self, n: int, addr, in_range) -> Command | None:
        if self.peer is not None and addr != self.peer and not self.halted:
            return self._refuse("foreign")
        if n > self.wire.max_command:
            return self._refuse("oversized")
        cmds = self.wire.decode(bytes(self._buf[:n]))
        if isinstance(cmds, str):
            return self._refuse(cmds)
        try:  # a datagram of several commands is refused whole if one is out of range
            ok = all([bool(in_range(c)) for c in cmds])
        except Exception:  # noqa: BLE001 - a range check must not let a packet raise
            ok = False
        if not ok:
            return self._refuse("out_of_range")
        cmd = cmds[-1]  # the last one stands, as the newest packet of a tick does
        if cmd.seq is None:  # no sequence on the wire: arrival order
            cmd = cmd._replace(seq=((self.last_seq or 0) + 1) % SEQ_MODULUS)
        if self.last_seq is not None:
            ahead = seq_ahead(cmd.seq, self.last_seq)
            if not 1 <= ahead <= SEQ_WINDOW and not self._resynced(cmd.seq):
                return self._refuse("stale" if ahead <= 0 else "jump")
        self.last_seq, self.peer, self.last_valid = cmd.seq, addr, self.clock()
        self._silence = 0.0
        self._chain = None
        if self.halted:
            self.halted = False
            self.counts["resumed"] += 1
        return cmd

    def _resynced(self, seq: int) -> bool:
        """Whether ``seq``, refused for its sequence alone, completes :data:`RESYNC` in a row
        each ahead of the one before (then the sequence restarts at it)."""
        chain = self._chain
        if chain is not None and 1 <= seq_ahead(seq, chain[0]) <= SEQ_WINDOW:
            chain = (seq, chain[1] + 1)
        else:
            chain = (seq, 1)
        self._chain = chain
        if chain[1] < RESYNC:
            return False
        self.counts["resynced"] += 1
        return True

    def _refuse(self, reason: str) -> None:
        self.counts[reason] += 1
        return None

    @property
    def rejected(self) -> int:
        """Datagrams refused so far (dropped ones are not judged, so not among them)."""
        return sum(self.counts[r] for r in REASONS)

    @property
    def connected(self) -> bool:
        """Whether a client has ever been accepted."""
        return self.peer is not None

    # --------------------------------------------------------------- watchdog
    def check_watchdog(self) -> bool:
        """True when the arm must hold: paired and silent for longer than the watchdog
        (the first time, the halt is counted; the peer still gets the state packets, and
        its next valid packet, any sequence number, resumes)."""
        if self.halted:
            return True
        if self.last_valid is None:
            return False
        silence = self.clock() - self.last_valid
        if silence > self.limits.watchdog:
            self.halted = True
            self.counts["watchdog_halts"] += 1
            self.trips.append((self._silence, silence))
            self.last_seq, self._chain = None, None
        self._silence = silence
        return self.halted

    @property
    def state(self) -> str:
        if self.halted:
            return "halted"
        return "waiting" if self.last_valid is None else "following"

    # ----------------------------------------------------------------- output
    def send(
        self, t: float, tip, force, joints, master_force=(0.0, 0.0, 0.0), to=None, psm=None
    ) -> None:
        """One tick's state to the peer (or ``to``), halted or not, in the wire format (one
        datagram or several; ``psm``: the CRTK PSM, for a format that says more than the
        binary state packet); never raises."""
        dest = to or self.peer
        flags, self.flags = self.flags, 0
        if dest is None:
            return
        self.seq += 1
        state = State(
            self.state,
            self.seq,
            self.ack,
            t,
            tuple(tip),
            tuple(force),
            tuple(joints),
            tuple(master_force),
            self.rejected,
            flags,
        )
        try:
            for datagram in self.wire.encode(state, psm):
                self.sock.sendto(datagram, dest)
        except OSError:
            self.counts["send_errors"] += 1
        else:
            self.counts["states_sent"] += 1

    def close(self) -> None:
        self.sock.close()

    def __enter__(self) -> "Bridge":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


SLIP = 0.01
"""[s] a loop this far behind its schedule slips: the schedule restarts from now (a burst of
ticks to catch up would send the client a burst of old states)."""


class Pacer:
    """Holds a loop to one tick per ``dt`` [s] of wall clock (sleeps; never busy-waits).

    A loop more than ``slip`` [s] behind (a busy machine) does not run ticks back to back
    to catch up: its schedule restarts from now, the time lost counted in ``slipped`` [s]
    and ``slips``; the simulation then runs behind the wall clock by that much."""

    def __init__(self, dt: float, enabled: bool = True, slip: float = SLIP):
        self.dt, self.enabled, self.slip = dt, enabled, slip
        self._t0: float | None = None
        self.late = 0  # ticks that started after their deadline
        self.slips = 0
        self.slipped = 0.0

    def start_of(self, k: int) -> float | None:
        """The scheduled wall-clock start [s, perf_counter] of tick ``k`` (None before the
        schedule starts, at the end of tick 1)."""
        return None if self._t0 is None else self._t0 + (k - 1) * self.dt

    def wait(self, k: int) -> None:
        if not self.enabled:
            return
        now = time.perf_counter()
        if self._t0 is None:
            self._t0 = now - k * self.dt
        delay = self._t0 + k * self.dt - now
        if delay > 0:
            time.sleep(delay)
            return
        self.late += 1
        if -delay > self.slip:
            self._t0 = now - k * self.dt
            self.slips += 1
            self.slipped += -delay


def _step_towards(current: np.ndarray, target: np.ndarray, limit: np.ndarray) -> np.ndarray:
    """``current`` moved towards ``target`` by at most ``limit`` per component."""
    return current + np.clip(target - current, -limit, limit)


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
    servo_cf force limit (:attr:`BridgeLimits.force`)."""

    def __init__(self, bridge: Bridge):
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
        self._T_wb = sc.T_world_base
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
        return -float(self._T_wb[2, :3] @ p_base + self._T_wb[2, 3])

    def _cap(self, p_base: np.ndarray):
        """The guard's deepest depth this tick, the set-point at ``p_base`` (base frame)."""
        return self.guard.cap(self._depth(p_base), self.psm.session.tool_force, self.dt)

    def _limited(self) -> None:
        self.bridge.counts["rate_limited"] += 1
        self.bridge.flags |= FLAG_LIMITED

    def _in_box_base(self, p_base: np.ndarray) -> bool:
        p = self._T_wb[:3, :3] @ p_base + self._T_wb[:3, 3]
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
                p = p + self._T_wb[2, :3] * (self._depth(p) - deepest)
                self.bridge.flags |= FLAG_LIMITED
            step, self.p = p - self.p, p
            psm.servo_cp(self.p, step / dt)
        elif self.mode == "servo_jp":
            limit = np.array(lim.joint_speed) * dt
            q = _step_towards(self.q, self.q_goal, limit)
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
            self.w = _step_towards(self.w, self.w_goal, limit)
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

    def __init__(self, bridge: Bridge, device: DeviceSpec, dt: float):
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
        pos = _step_towards(self._pos, self._goal, limit)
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


class BridgeClient:
    """A client of the bridge (what an external process does; the tests use it).

    Args:
        address: the bridge's (host, port).
        timeout: how long :meth:`state` waits for a packet [s].
    """

    def __init__(self, address, timeout: float = 0.5):
        self.address = address
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.timeout = timeout
        self.sock.settimeout(timeout)
        self.seq = 0

    def send(self, kind: str, values=(0.0,) * 6) -> None:
        self.seq += 1
        self.sock.sendto(encode_command(kind, self.seq, values), self.address)

    def send_raw(self, data: bytes) -> None:
        self.sock.sendto(data, self.address)

    def state(self) -> State | None:
        """The next state packet (None on timeout or a bad packet)."""
        try:
            data = self.sock.recv(MAX_DATAGRAM)
        except (TimeoutError, OSError):
            return None
        return decode_state(data)

    def drain(self) -> State | None:
        """The newest state packet waiting (None if none)."""
        newest = None
        self.sock.setblocking(False)
        try:
            while True:
                try:
                    data = self.sock.recv(MAX_DATAGRAM)
                except (BlockingIOError, InterruptedError, OSError):
                    break
                newest = decode_state(data) or newest
        finally:
            self.sock.settimeout(self.timeout)
        return newest

    def close(self) -> None:
        self.sock.close()

    def __enter__(self) -> "BridgeClient":
        return self

    def __exit__(self, *exc) -> None:
        self.close()
