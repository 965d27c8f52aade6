"""The UDP bridge: a real localhost client palpates through it, the watchdog halts the
arm, and hostile packets are refused and counted (docs/teleop.md)."""

import math
import select
import socket
import struct
import threading
import time
import zlib

import numpy as np
import pytest
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from tissuesim import library
from tissuesim.arm.psm import DH_TABLE
from tissuesim.drivers.teleop import CRTKDriver
from tissuesim.session import Session
from tissuesim.teleop.bridge import REASONS, Bridge, BridgeLimits
from tissuesim.teleop.bridge_client import BridgeClient
from tissuesim.teleop.experiment import Setup, scene_spec
from tissuesim.teleop.limits import WORKSPACE_BOX, SlaveLimits
from tissuesim.teleop.loop import run_lumped
from tissuesim.teleop.packets import (
    COMMAND_SIZE,
    FLAG_DROPPED,
    FLAG_LIMITED,
    KINDS,
    decode_command,
    decode_state,
    encode_command,
)
from tissuesim.teleop.psm_service import PSMBridge
from tissuesim.teleop.sequence import RESYNC, SEQ_WINDOW, seq_ahead
from tissuesim.teleop.udp_master import UDPMaster

LIVER = library.get("beef-liver-nonlinear").model_params()
JOIN = 20.0  # [s] longest wait for a client thread


def _session(nodes: int = 8) -> Session:
    spec, specific = scene_spec(Setup(LIVER), nodes)
    return Session(spec, specific)


def _times(seconds: float) -> np.ndarray:
    return np.arange(int(round(seconds / 1e-3)) + 1) * 1e-3


def _accounted(bridge: Bridge) -> bool:
    c = bridge.counts
    return c["received"] == bridge.rejected + c["accepted"] + c["superseded"] + c["dropped"]


def _spy_on_accepted(bridge: Bridge) -> list:
    """The commands ``bridge`` accepts from now on, as they are accepted (a list it fills)."""
    accepted = []
    receive = bridge.receive

    def spy(check):
        cmd = receive(check)
        if cmd is not None:
            accepted.append(cmd)
        return cmd

    bridge.receive = spy
    return accepted


def _assert_within_limits(session, rec, accepted, lo, hi) -> np.ndarray:
    """No command ``accepted`` was out of range, and the arm of ``rec`` stayed in its joint
    range and, within a tick's overrun, in the world box ``lo``..``hi`` [m]: the limits from
    the DH table and the box, not from the bridge's code. Returns the tip's path [m]."""
    lower = np.array([row.lower for row in DH_TABLE])
    upper = np.array([row.upper for row in DH_TABLE])
    T, arm = session.scene.T_world_base, session.scene.arm

    def inside(p_base) -> bool:
        p = T[:3, :3] @ np.asarray(p_base) + T[:3, 3]
        return bool(np.all(p >= lo) and np.all(p <= hi))

    for cmd in accepted:
        v = np.array(cmd.values)
        if cmd.kind == "servo_cp":
            assert inside(v[:3])
        elif cmd.kind == "servo_jp":
            assert np.all(v >= lower) and np.all(v <= upper) and inside(arm.fk(v)[:3, 3])
        elif cmd.kind == "servo_cf":
            assert np.linalg.norm(v[:3]) <= 5.0 and np.linalg.norm(v[3:]) <= 0.05
    q = np.column_stack([rec[name] for name in rec.joint_columns])
    assert np.all(q >= lower - 1e-9) and np.all(q <= upper + 1e-9)
    tip = np.column_stack([rec[f"tip_{a}_m"] for a in "xyz"])
    margin = 1e-4  # [m] a force command may overrun the box by one tick before it halts
    assert np.all(tip >= lo - margin) and np.all(tip <= hi + margin)
    return tip


WAIT = 5.0  # [s] longest wait for a datagram on the loopback (generous: a loaded machine)


def _readable(sock: socket.socket) -> bool:
    """Wait (at most WAIT) until ``sock`` has a datagram."""
    return bool(select.select([sock], [], [], WAIT)[0])


def _one(bridge: Bridge, send) -> bool:
    """``send()`` one datagram and let the bridge judge it; whether it was accepted."""
    before = bridge.counts["received"]
    send()
    assert _readable(bridge.sock)
    accepted = bridge.receive(lambda cmd: True) is not None
    assert bridge.counts["received"] == before + 1
    return accepted


# ----------------------------------------------------------------- palpation
def test_a_udp_client_palpates_the_psm_and_the_watchdog_halts_the_arm():
    session = _session()
    states, errors = [], []
    with Bridge(BridgeLimits(watchdog=0.05)) as bridge:
        service = PSMBridge(bridge)

        def client():
            try:
                with BridgeClient(bridge.address, timeout=2.0) as c:
                    c.send("hold")
                    first = c.state()
                    p0 = np.array(first.tip)
                    # the press follows the session's clock (its state packets): on a busy
                    # machine a wall clock would outrun it, and the set-point would run
                    el, deadline = 0.0, time.perf_counter() + JOIN
                    while el < 1.0 and time.perf_counter() < deadline:
                        depth = 5e-4 + 2.5e-3 * np.sin(np.pi * el / 1.0) ** 2  # in and out
                        c.send("servo_cp", (*(p0 - [0.0, 0.0, depth]), 0.0, 0.0, 0.0))
                        if (s := c.drain()) is not None:
                            states.append(s)
                            el = s.time - first.time
                        time.sleep(5e-4)
            except Exception as exc:  # noqa: BLE001 - reported by the test
                errors.append(exc)

        thread = threading.Thread(target=client, daemon=True)
        thread.start()
        rec = session.run(CRTKDriver(_times(1.6), service, service.start))
        thread.join(JOIN)
    assert not thread.is_alive() and not errors
    forces = [s.force[2] for s in states]
    assert max(forces) > 0.1  # [N] the client received the palpation's force (achieved 0.16)
    assert rec["depth_m"].max() > 2.0e-3  # the tool went 2 mm into the tissue (achieved 2.5)
    assert rec["depth_m"][-1] < 5e-4  # and came back out
    # the watchdog: one halt, at the first check after 50 ms of silence
    assert bridge.counts["watchdog_halts"] == 1 and len(service.halts) == 1
    ((before, at),) = bridge.trips
    assert before <= 0.05 < at
    # once halted the arm stays where it was
    k = int(round(service.halts[0] / 1e-3))
    tip = np.column_stack([rec[f"tip_{a}_m"] for a in "xyz"])
    # the servo's lag behind the frozen set-point is all that moves it
    assert np.max(np.linalg.norm(tip[k:] - tip[k], axis=1)) <= 5e-5  # [m] achieved 2.2e-5
    assert _accounted(bridge) and bridge.rejected == 0


def test_an_external_master_drives_the_teleoperation_over_udp():
    """``--operator udp``: the client is the master; it receives the force to render."""
    setup = Setup(LIVER, "direct", duration=1.5)
    states, errors = [], []
    with Bridge(BridgeLimits(watchdog=0.05)) as bridge:
        master = UDPMaster(bridge, setup.device, setup.dt)
        loop = setup.loop(master)

        def client():
            try:
                with BridgeClient(bridge.address, timeout=2.0) as c:
                    t0 = time.perf_counter()
                    while (el := time.perf_counter() - t0) < 0.8:
                        travel = 0.135 * min(el / 0.5, 1.0)  # 4 mm x 30 at the slave, after 15 mm
                        c.send("master", (0.0, 0.0, -travel, 0.0, 0.0, 0.0))
                        if (s := c.drain()) is not None:
                            states.append(s)
                        time.sleep(5e-4)
            except Exception as exc:  # noqa: BLE001
                errors.append(exc)

        thread = threading.Thread(target=client, daemon=True)
        thread.start()
        trace = run_lumped(loop, setup.tissue, stop_when_done=False)
        thread.join(JOIN)
    assert not thread.is_alive() and not errors
    assert max(s.master_force[2] for s in states) > 5.0  # [N] x10 the slave's (achieved 11.2)
    assert trace["slave_depth_m"].max() > 3.5e-3  # [m] achieved 4.0e-3
    assert len(master.halts) == 1  # silent after 0.8 s: the handle, so the slave, holds
    k = int(round(master.halts[0] / setup.dt))
    assert np.ptp(trace["slave_target_m"][k:]) == 0.0


# ---------------------------------------------------------------------- fuzz
def _valid(kind_code: int, seq: int, values) -> bytes:
    return encode_command(KINDS[kind_code], seq, values)


finite = st.floats(allow_nan=False, allow_infinity=False, min_value=-1e6, max_value=1e6)
anything = st.floats(allow_nan=True, allow_infinity=True)
packet = st.one_of(
    st.binary(max_size=2 * COMMAND_SIZE),  # noise
    st.builds(
        _valid,
        st.sampled_from(sorted(KINDS)),
        st.integers(0, 2**32 - 1),
        st.tuples(*[anything] * 6),
    ),  # well formed, any values
    st.builds(
        _valid, st.sampled_from([1, 2, 3]), st.integers(0, 200), st.tuples(*[finite] * 6)
    ),  # plausible, often out of range
    st.builds(
        lambda b, i, x: b[:i] + bytes([b[i] ^ x]) + b[i + 1 :],
        st.just(encode_command("servo_cp", 5, (0.0, 0.0, -0.08, 0.0, 0.0, 0.0))),
        st.integers(0, COMMAND_SIZE - 1),
        st.integers(1, 255),
    ),  # one byte flipped
    st.just(b"\x00" * 3000),  # oversized
)


# commands near the workspace's edge (base frame; joints about home; forces about the limit),
# some inside it and some not
command = st.one_of(
    st.tuples(
        st.just("servo_cp"),
        st.tuples(
            st.floats(-0.004, 0.004),
            st.floats(-0.004, 0.004),
            st.floats(-0.088, -0.080),
            *[st.just(0.0)] * 3,
        ),
    ),
    st.tuples(
        st.just("servo_jp"),
        st.tuples(
            *[st.floats(-0.05, 0.05)] * 2, st.floats(0.075, 0.086), *[st.floats(-0.5, 0.5)] * 3
        ),
    ),
    st.tuples(st.just("servo_cf"), st.tuples(*[st.floats(-8.0, 8.0)] * 3, *[st.just(0.0)] * 3)),
    st.tuples(st.just("hold"), st.just((0.0,) * 6)),
)


@settings(
    derandomize=True,
    database=None,
    max_examples=25,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow],
)
@given(
    st.lists(st.tuples(st.integers(1, 50), command), min_size=5, max_size=30),
    st.lists(st.tuples(st.integers(1, 50), packet), max_size=30),
)
def test_hostile_packets_never_move_the_arm_outside_its_limits_and_are_counted(stream, noise):
    """A client streams commands near the workspace's edge (increasing sequence numbers) and,
    from the same address (the worst case: a spoofed peer), hostile datagrams."""
    session = _session(nodes=2)
    box = (0.002, 0.002, 0.001, 0.002)  # a small box: 60 ms at 50 mm/s would leave it
    with (
        Bridge(BridgeLimits(realtime=False, box=box)) as bridge,
        socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sender,
    ):
        sender.bind(("127.0.0.1", 0))
        service = PSMBridge(bridge)
        by_tick: dict[int, list[bytes]] = {}
        for seq, (k, (kind, values)) in enumerate(sorted(stream, key=lambda e: e[0]), start=1):
            by_tick.setdefault(k, []).append(encode_command(kind, 1000 + seq, values))
        for k, data in noise:
            by_tick.setdefault(k, []).append(data)
        accepted = _spy_on_accepted(bridge)

        def controller(psm, k):
            for data in by_tick.get(k, []):
                sender.sendto(data, bridge.address)
            service(psm, k)

        rec = session.run(CRTKDriver(_times(0.06), controller, service.start))
        assert bridge.counts["received"] == len(stream) + len(noise)  # loopback loses nothing
        assert _accounted(bridge)  # every packet applied, superseded or refused by name
    lo = np.array([-box[0], -box[1], -box[2]])
    hi = np.array([box[0], box[1], box[3]])
    tip = _assert_within_limits(session, rec, accepted, lo, hi)
    speed = np.linalg.norm(np.diff(tip, axis=0), axis=1) / 1e-3
    assert speed.max() <= 0.1  # [m/s] steps the arm can follow (limit 0.05; achieved 0.043)


@settings(derandomize=True, database=None, max_examples=200, deadline=None)
@given(st.lists(packet, min_size=1, max_size=20))
def test_the_socket_counts_every_datagram_and_never_raises(datagrams):
    with (
        Bridge(BridgeLimits(realtime=False)) as bridge,
        socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sender,
    ):
        sender.bind(("127.0.0.1", 0))
        for d in datagrams:
            sender.sendto(d, bridge.address)
        bridge.receive(lambda cmd: True)
        assert bridge.counts["received"] == len(datagrams)
        assert _accounted(bridge)
        oversized = sum(len(d) > COMMAND_SIZE for d in datagrams)
        assert bridge.counts["oversized"] == oversized


def test_a_far_command_is_followed_at_the_tip_speed_limit():
    """A valid target 8 mm away: the set-point goes there at 50 mm/s, not in one tick."""
    session = _session(nodes=2)
    seen = []
    with Bridge(BridgeLimits(realtime=False)) as bridge, BridgeClient(bridge.address) as c:
        service = PSMBridge(bridge)

        def controller(psm, k):
            if k == 1:
                seen.append(psm.measured_cp()[:3, 3].copy())
            p0 = seen[0]  # the same target, streamed (the watchdog wants a stream)
            c.send("servo_cp", (p0[0] + 0.008, p0[1], p0[2], 0.0, 0.0, 0.0))
            time.sleep(2e-5)  # let the datagram arrive
            service(psm, k)
            seen.append(psm.setpoint_cp()[:3, 3].copy())

        session.run(CRTKDriver(_times(0.3), controller, service.start))
    x = np.array(seen[1:])[:, 0] - seen[0][0]
    assert np.all(np.diff(x) <= 0.05e-3 + 1e-9)  # [m per tick] 50 mm/s
    assert x[-1] == pytest.approx(0.008, abs=1e-9)  # there after 0.16 s (achieved 5e-16)
    assert bridge.counts["rate_limited"] >= 150  # 8 mm / 0.05 mm: 159 limited ticks counted


def test_each_check_refuses_what_it_should_and_names_it():
    good = encode_command("servo_cp", 10, (0.0, 0.0, -0.08, 0.0, 0.0, 0.0))
    assert decode_command(good).kind == "servo_cp"
    assert decode_command(good[:-1]) == "size"
    assert decode_command(b"XXXX" + good[4:]) == "malformed"  # magic (and its checksum)
    flipped = good[:20] + bytes([good[20] ^ 0x01]) + good[21:]  # a value bit, old checksum
    assert decode_command(flipped) == "malformed"
    body = bytearray(good[:64])
    body[16:24] = struct.pack("<d", float("nan"))
    assert decode_command(bytes(body) + struct.pack("<I", zlib.crc32(body))) == "non_finite"
    body = bytearray(good[:64])
    body[5] = 9  # unknown kind, checksum right
    assert decode_command(bytes(body) + struct.pack("<I", zlib.crc32(body))) == "malformed"
    with Bridge(BridgeLimits(realtime=False)) as bridge, BridgeClient(bridge.address) as c:
        other = BridgeClient(bridge.address)
        try:
            c.send("servo_cp", (0.0, 0.0, -0.08, 0.0, 0.0, 0.0))  # seq 1: pairs
            c.seq = 0
            c.send("servo_cp", (0.0, 0.0, -0.08, 0.0, 0.0, 0.0))  # seq 1 again: stale
            other.send("hold")  # not the peer
            c.send("servo_cp", (1.0, 0.0, -0.08, 0.0, 0.0, 0.0))  # refused by the range check
            c.send_raw(b"\x01" * 5000)
            time.sleep(0.01)
            bridge.receive(lambda cmd: cmd.values[0] == 0.0)
        finally:
            other.close()
        assert {r: bridge.counts[r] for r in REASONS if bridge.counts[r]} == {
            "stale": 1,
            "foreign": 1,
            "out_of_range": 1,
            "oversized": 1,
        }
        assert bridge.counts["accepted"] == 1


def test_the_bridge_listens_on_localhost_unless_told_otherwise():
    with Bridge() as bridge:
        assert bridge.address[0] == "127.0.0.1" and bridge.address[1] > 0


def test_bridge_limits_refuse_nonsense():
    from tissuesim.errors import ParameterError

    with pytest.raises(ParameterError, match="watchdog"):
        BridgeLimits(watchdog=0.0)
    with pytest.raises(ParameterError, match="port"):
        BridgeLimits(port=70000)


# ------------------------------------------------------------ sequence numbers
HOLD = (0.0,) * 6


def test_sequence_numbers_wrap_around():
    with Bridge(BridgeLimits(realtime=False)) as bridge, BridgeClient(bridge.address) as c:
        c.seq = 2**32 - 4  # the next ones: 2^32 - 3 .. 2^32 - 1, then 0, 1
        assert all(_one(bridge, lambda: c.send("hold")) for _ in range(5))
        assert bridge.last_seq == 1 and bridge.counts["stale"] == bridge.counts["jump"] == 0
    assert seq_ahead(0, 2**32 - 1) == 1 and seq_ahead(2**32 - 1, 5) == -6


@pytest.mark.parametrize(
    ("jump", "refused"),
    [(-6, 0), (SEQ_WINDOW, RESYNC - 1), (SEQ_WINDOW + 1, 0), (2**31 - 1, 0)],
    ids=["behind: seq 2^32-1", "ahead inside the window", "just beyond it", "half the range"],
)
def test_no_single_packet_locks_the_client_out(jump, refused):
    """A hostile packet from the client's own address with a sequence number ``jump`` ahead
    of the client's: the client loses at most RESYNC - 1 packets, then is followed again."""
    with Bridge(BridgeLimits(realtime=False)) as bridge, BridgeClient(bridge.address) as c:
        assert all(_one(bridge, lambda: c.send("hold")) for _ in range(5))
        hostile = encode_command("hold", (c.seq + jump) % 2**32, HOLD)
        _one(bridge, lambda: c.send_raw(hostile))
        mine = [_one(bridge, lambda: c.send("hold")) for _ in range(8)]
        assert mine == [False] * refused + [True] * (8 - refused)
        assert bridge.last_seq == c.seq and bridge.counts["resynced"] == (refused > 0)


def test_replayed_packets_never_restart_the_sequence():
    with Bridge(BridgeLimits(realtime=False)) as bridge, BridgeClient(bridge.address) as c:
        for _ in range(3):
            _one(bridge, lambda: c.send("hold"))
        old = encode_command("hold", 2, HOLD)
        assert not any(_one(bridge, lambda: c.send_raw(old)) for _ in range(2 * RESYNC))
        assert bridge.counts["stale"] == 2 * RESYNC and bridge.counts["resynced"] == 0


# ------------------------------------------------------------------ the halt
class Ticks:
    """A clock that advances one tick per call of :meth:`tick` (the watchdog's, in tests)."""

    def __init__(self, dt: float = 1e-3):
        self.now, self.dt = 0.0, dt

    def __call__(self) -> float:
        return self.now

    def tick(self) -> None:
        self.now += self.dt


def test_the_watchdog_halt_is_sent_and_the_client_resumes_with_a_new_sequence():
    clock = Ticks()
    setup = Setup(LIVER)
    limits = BridgeLimits(realtime=False, watchdog=0.05)
    with Bridge(limits, clock=clock) as bridge, BridgeClient(bridge.address, WAIT) as c:
        master = UDPMaster(bridge, setup.device, setup.dt)

        def tick(send: bool):
            if send:
                c.send("master", (0.0, 0.0, -0.01, 0.0, 0.0, 0.0))
                assert _readable(bridge.sock)
            clock.tick()
            master.step(0.0)
            return c.state()  # every tick a state packet, halted or not

        following = [tick(True) for _ in range(10)]
        silent = [tick(False) for _ in range(100)]
        c.seq = 0  # the client restarts its sequence
        back = [tick(True) for _ in range(3)]
        me = c.sock.getsockname()
    assert None not in following + silent + back  # the stream never stopped
    assert [s.state for s in following] == ["following"] * 10
    states = [s.state for s in silent]
    first = states.index("halted")
    assert 49 <= first <= 51  # [ticks] the first check after 50 ms of silence
    assert states[first:] == ["halted"] * (100 - first)
    assert [s.state for s in back] == ["following"] * 3 and [s.ack for s in back] == [1, 2, 3]
    assert bridge.counts["watchdog_halts"] == 1 and bridge.counts["resumed"] == 1
    assert len(master.halts) == 1 and bridge.peer == me


def test_while_halted_a_restarted_client_may_take_over():
    clock = Ticks()
    with (
        Bridge(BridgeLimits(realtime=False, watchdog=0.01), clock=clock) as bridge,
        BridgeClient(bridge.address) as old,
        BridgeClient(bridge.address) as new,
    ):
        assert _one(bridge, lambda: old.send("hold"))
        assert not _one(bridge, lambda: new.send("hold"))  # paired: foreign
        clock.now = 1.0
        assert bridge.check_watchdog()
        assert _one(bridge, lambda: new.send("hold"))  # halted: it takes over
        assert bridge.peer == new.sock.getsockname() and not bridge.halted


# ------------------------------------------------------------------ the flood
def test_a_flood_is_read_within_the_tick_budget_and_the_rest_dropped_and_counted():
    limits = BridgeLimits(realtime=False, read_limit=32, drop_limit=64)
    with (
        Bridge(limits) as bridge,
        BridgeClient(bridge.address, WAIT) as c,
    ):
        for i in range(400):
            c.send_raw(bytes([i % 256]) * 10)
        assert _readable(bridge.sock)
        bridge.receive(lambda cmd: True)
        c_ = bridge.counts
        assert c_["received"] - c_["dropped"] == 32  # judged: the budget, no more
        assert 0 < c_["dropped"] <= 64 and c_["size"] == 32
        assert _accounted(bridge)
        bridge.send(0.0, (0.0,) * 3, (0.0,) * 3, (0.0,) * 6, to=c.sock.getsockname())
        state = c.state()
        assert state.flags & FLAG_DROPPED and bridge.flags == 0  # said once, then cleared


# ---------------------------------------------------------- fuzz, master mode
BREAST = library.get("phase2-15-chicken-breast")
MEASURED = BREAST.validity.depth_m
handle = st.floats(-0.3, 0.3)  # [m] the device's travel is 0.25: some beyond it
master_packet = st.one_of(
    packet,
    st.builds(
        lambda seq, z, rest: encode_command("master", seq, (0.0, 0.0, z, *rest)),
        st.integers(0, 2**32 - 1),
        handle,
        st.sampled_from([(0.0, 0.0, 0.0), (1.0, 0.0, 0.0)]),
    ),
)


FELT = 0.3  # [N] a low felt-force limit, so that the fuzz reaches it (the CLI's: 5 N)
OVERSHOOT = 3e-5  # [m] the servo running past the limit (the stop from 50 mm/s it avoids: 0.23 mm)


@settings(max_examples=40, suppress_health_check=[HealthCheck.too_slow])
@given(
    st.lists(st.tuples(st.integers(1, 300), st.integers(1, 200), handle), min_size=1, max_size=6),
    st.lists(st.tuples(st.integers(1, 300), master_packet), max_size=40),
    st.sampled_from([(MEASURED, math.inf), (MEASURED, FELT), (WORKSPACE_BOX[2], math.inf)]),
)
def test_no_packet_raises_takes_the_slave_beyond_its_limits_or_stops_the_state_stream(
    presses, noise, bounds
):
    """An external master over the wire format: a client streaming handle positions (each
    press held for a while, any position up to beyond the travel, with gaps that trip the
    watchdog) and, from its own address, hostile datagrams."""
    clock = Ticks()
    depth, felt = bounds
    limits = SlaveLimits(depth=depth, force=felt)
    setup = Setup(BREAST.model_params(), duration=0.3, limits=limits)
    by_tick: dict[int, list[bytes]] = {}
    handle_at = {}
    for k0, n, z in presses:
        handle_at.update({k: z for k in range(k0, k0 + n)})
    for seq, k in enumerate(sorted(handle_at), start=1):
        z = handle_at[k]
        by_tick.setdefault(k, []).append(encode_command("master", seq, (0.0, 0.0, z, 0, 0, 0)))
    for k, data in noise:
        by_tick.setdefault(k, []).append(data)
    states = []
    with (
        Bridge(BridgeLimits(realtime=False, watchdog=0.02), clock=clock) as bridge,
        BridgeClient(bridge.address, WAIT) as c,
    ):
        master = UDPMaster(bridge, setup.device, setup.dt)
        step = master.step
        paired_at = []

        def stepped(push, fx=0.0, fy=0.0):
            k = master.k + 1
            for data in by_tick.get(k, []):
                c.send_raw(data)
            if k in by_tick:
                assert _readable(bridge.sock)
            clock.tick()
            step(push, fx, fy)
            if bridge.connected:
                paired_at.append(k)
                states.append(decode_state(c.sock.recv(2048)))

        master.step = stepped
        loop = setup.loop(master)
        trace = run_lumped(loop, setup.tissue, stop_when_done=False)
        assert _accounted(bridge)
    # the slave is never sent beyond the depth limit, nor out of the box; the arm runs past
    # it by its servo's lag at most, small as the target slows down before the limit
    command, force = trace["slave_command_m"], trace["slave_force_N"]
    assert command.max() <= depth
    assert trace["slave_depth_m"].max() <= depth + OVERSHOOT
    assert command.min() >= -WORKSPACE_BOX[3]
    # and never pressed deeper once it measured the felt-force limit
    k = np.flatnonzero(force[:-1] >= felt) + 1
    assert np.all(command[k] <= command[k - 1])
    # the state stream: one packet every tick from the pairing on, whatever came
    if paired_at:
        assert len(states) == setup.steps - paired_at[0] + 1 == bridge.counts["states_sent"]
        assert None not in states
        halted = [s.state == "halted" for s in states]
        assert sum(halted) >= bridge.counts["watchdog_halts"]
    for name, n in (*loop.guard.counts.items(), *bridge.counts.items()):
        if n and name in ("depth_limited", "force_limited", "watchdog_halts", "resynced"):
            event(name)  # what the examples reached (--hypothesis-show-statistics)
    limited = sum(loop.guard.counts.values())
    if limited:
        assert any(s.flags & FLAG_LIMITED for s in states)


# ------------------------------------------------------------- the PSM's guard
@pytest.mark.parametrize("felt", [math.inf, 0.02], ids=["depth", "force"])
def test_the_psm_service_stops_at_the_box_floor_and_at_the_force_limit(felt):
    """servo_cp streamed to the floor of a box 2 mm deep (the tissue's measured depth, for
    ``tissuesim serve``), from 0.5 mm above the surface: the set-point slows down and stops
    at the floor, so that the arm does not run past it; with a 0.02 N force limit it goes no
    deeper once the tool measures the limit."""
    session = _session(nodes=4)
    box = (0.015, 0.015, 0.002, 0.03)
    target = 0.002 - 1e-9  # [m] below the surface: the floor (less its rounding)
    setpoint, force = [], []
    limits = BridgeLimits(realtime=False, box=box, force=min(felt, 5.0))
    with Bridge(limits) as bridge, BridgeClient(bridge.address) as c:
        service = PSMBridge(bridge)
        T = session.scene.T_world_base

        def controller(psm, k):
            p = np.linalg.solve(T[:3, :3], np.array([0.0, 0.0, -target]) - T[:3, 3])
            c.send("servo_cp", (*p, 0.0, 0.0, 0.0))
            assert select.select([bridge.sock], [], [], WAIT)[0]
            force.append(psm.session.tool_force)  # [N] measured before this tick's command
            service(psm, k)
            setpoint.append(service._depth(service.p))

        rec = session.run(CRTKDriver(_times(0.4), controller, service.start))
    setpoint, force = np.array(setpoint), np.array(force)
    if felt == math.inf:  # the floor: the command is cut to it, the arm runs past it little
        assert setpoint.max() <= 0.002 + 1e-12 and setpoint[-1] > 0.002 - 1e-6
        assert rec["depth_m"].max() <= 0.002 + 3e-5  # [m] achieved 2.014e-3
        assert service.guard.counts["speed_limited"] > 0  # slowed down before the floor
    else:  # never deeper once the tool measures the limit
        k = np.flatnonzero(force[1:] >= felt) + 1
        assert k.size > 0 and np.all(setpoint[k] <= setpoint[k - 1] + 1e-12)
        assert service.guard.counts["force_limited"] > 0
        print("F", setpoint.max(), force.max(), dict(service.guard.counts))
        assert setpoint.max() < 0.002 - 1e-4  # [m] stopped short by the force (at 1.85e-3)
