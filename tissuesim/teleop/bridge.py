"""A UDP bridge at 1 kHz: an external process drives the simulated PSM and receives its force.

Two services on one socket machinery (:class:`Bridge`, here), in one of two wire formats:
the binary packets of :mod:`tissuesim.teleop.packets` or the dVRK socket streamer's JSON
with CRTK names (:mod:`tissuesim.teleop.streamer`):

- :class:`~tissuesim.teleop.psm_service.PSMBridge` (a controller for
  :class:`~tissuesim.drivers.teleop.CRTKDriver`): ``servo_cp``, ``servo_jp``,
  ``servo_cf`` and ``hold`` commands applied to the PSM through its CRTK interface;
  every tick a state packet goes back (``measured_cp``, ``measured_cf``,
  ``measured_js``);
- :class:`~tissuesim.teleop.udp_master.UDPMaster` (a master for
  :class:`~tissuesim.teleop.loop.Teleoperation`): ``master`` commands give the master
  handle's position; the simulator runs the teleoperation (scaling, channel,
  architecture, slave) and sends back the force to render.

Both are paced to the wall clock (:mod:`tissuesim.teleop.pacer`);
:class:`~tissuesim.teleop.bridge_client.BridgeClient` is a client. The services, the
client and the sequence rule's names stay importable from here: the bridge's users
(docs/teleop.md, the tests, ``scripts/bench_teleop.py``) know them as this module's.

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
4. ``stale`` and ``jump``: the sequence number (:mod:`tissuesim.teleop.sequence`,
   serial-number arithmetic modulo 2^32, so the sequence may wrap): ``stale`` when it
   is not ahead of the last accepted one (duplicates, reordering, replays), ``jump``
   when it is ahead by more than :data:`~tissuesim.teleop.sequence.SEQ_WINDOW`. So that
   no single packet can lock a client out, :data:`~tissuesim.teleop.sequence.RESYNC`
   packets in a row refused for their sequence alone restart the sequence at the last
   of them (``resynced``). After a halt (and before pairing) any sequence number starts
   anew. A format without sequence numbers (the dVRK's JSON) is taken in arrival order:
   each accepted datagram gets the next number, so these rules never refuse it.

Bounded work per tick: at most :attr:`BridgeLimits.read_limit` datagrams are judged
per tick; up to :attr:`BridgeLimits.drop_limit` more waiting are read and dropped
unjudged (``dropped``), and the socket's receive buffer is kept small
(:attr:`BridgeLimits.receive_buffer`) so that the kernel drops the rest of a flood
before it queues up behind the newest packets.

Accepted commands never jump: each tick the set-point moves towards the newest
one by at most what the arm can follow (tip speed, joint speeds, force rate,
master speed; :func:`~tissuesim.teleop.limits.step_towards`); a command so limited is
counted as ``rate_limited``. Several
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

from tissuesim.errors import ParameterError
from tissuesim.teleop.limits import WORKSPACE_BOX
from tissuesim.teleop.packets import FLAG_DROPPED, MAX_DATAGRAM, BinaryFormat, Command, State
from tissuesim.teleop.sequence import Sequence

__all__ = ["REASONS", "Bridge", "BridgeLimits"]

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
        self.sequence = Sequence()
        self.last_valid: float | None = None  # clock time of the last accepted packet
        self.halted = False
        self.seq = 0
        self.ack = 0
        self.flags = 0  # of the next state packet (FLAG_LIMITED is the service's to set)
        self.trips: list[tuple[float, float]] = []  # (silence at the check before, at the trip)
        self._silence = 0.0
        self._buf = bytearray(MAX_DATAGRAM)

    @property
    def last_seq(self) -> int | None:
        """The last accepted sequence number (None: the next valid packet starts one)."""
        return self.sequence.last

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
            cmd = cmd._replace(seq=self.sequence.next_arrival())
        verdict = self.sequence.judge(cmd.seq)
        if verdict in ("stale", "jump"):
            return self._refuse(verdict)
        if verdict == "resynced":
            self.counts["resynced"] += 1
        self.sequence.accept(cmd.seq)
        self.peer, self.last_valid = addr, self.clock()
        self._silence = 0.0
        if self.halted:
            self.halted = False
            self.counts["resumed"] += 1
        return cmd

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
            self.sequence.restart()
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
