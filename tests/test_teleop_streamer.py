"""The dVRK socket streamer's JSON (``--format dvrk-json``): a client written from the dVRK's
message shapes (jhu-saw/sawSocketStreamer, jhu-dvrk/sawIntuitiveResearchKit
``share/socket-streamer/``; docs/teleop.md section 7) with plain ``json`` and ``socket``,
not tissuesim's encoder, palpates the PSM through the bridge; hostile datagrams are
refused and counted and never move the arm out of its limits."""

import json
import math
import socket
import threading
import time

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from test_teleop_bridge import (
    JOIN,
    _accounted,
    _assert_within_limits,
    _session,
    _spy_on_accepted,
    _times,
    command,
)

from tissuesim.drivers.teleop import CRTKDriver
from tissuesim.teleop.bridge import Bridge, BridgeLimits
from tissuesim.teleop.psm_service import PSMBridge
from tissuesim.teleop.streamer import DvrkJson

READS = {"measured_js", "setpoint_js", "measured_cp", "measured_cf", "operating_state"}
BUFFER = 1024  # [bytes] the dVRK streamer's receive buffer: what a dVRK-side reader holds


class StreamerClient:
    """What a dVRK user's script does with the streamer: JSON objects keyed by CRTK names."""

    def __init__(self, address):
        self.address = address
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.setblocking(False)
        self.latest: dict = {}  # command name -> newest payload
        self.datagrams: list[bytes] = []

    def send(self, message: dict) -> None:
        self.sock.sendto(json.dumps(message).encode(), self.address)

    def read(self) -> list[tuple[str, dict]]:
        """Every datagram waiting, as (name, payload); each holds one command."""
        out = []
        while True:
            try:
                data = self.sock.recv(4096)
            except (BlockingIOError, InterruptedError):
                return out
            self.datagrams.append(data)
            for name, payload in json.loads(data).items():
                self.latest[name] = payload
                out.append((name, payload))

    def close(self) -> None:
        self.sock.close()


def test_a_dvrk_client_presses_with_servo_cp_and_servo_jp_holds_and_sees_the_halt():
    session = _session()
    log, errors = [], []  # (phase, name, payload)
    # a client thread on a busy machine may miss 50 ms: the halt it is to see comes from a
    # longer silence than any gap of its stream
    with Bridge(BridgeLimits(watchdog=0.2), wire=DvrkJson()) as bridge:
        service = PSMBridge(bridge)

        def client():
            c = StreamerClient(bridge.address)
            try:
                deadline = time.perf_counter() + JOIN
                # operating_state is the last datagram of a tick: then the others are in
                while "operating_state" not in c.latest and time.perf_counter() < deadline:
                    c.send({"hold": ""})
                    c.read()
                    time.sleep(1e-3)
                pose = c.latest["measured_cp"]["Position"]
                p0, R = np.array(pose["Translation"]), pose["Rotation"]
                q0 = np.array(c.latest["measured_js"]["Position"])

                def sim() -> float:  # [s] the session's clock, from its state
                    return c.latest["operating_state"]["Timestamp"]

                def phase(name, seconds, message):
                    """``message(t)`` streamed for ``seconds`` of the session's clock (on a
                    busy machine a wall clock would outrun it); silent: of the wall clock,
                    which the watchdog counts."""
                    clock = sim if message is not None else time.perf_counter
                    t0 = clock()
                    while (el := clock() - t0) < seconds and time.perf_counter() < deadline:
                        if message is not None:
                            c.send(message(el))
                        log.extend((name, n, p) for n, p in c.read())
                        time.sleep(5e-4)

                def press_cp(el):  # 3 mm down (2.5 mm into the tissue) over 0.3 s
                    p = p0 - [0.0, 0.0, 3e-3 * min(el / 0.3, 1.0)]
                    return {"servo_cp": {"Goal": {"Rotation": R, "Translation": list(p)}}}

                def press_jp(el):  # the insertion 3 mm deeper over 0.3 s, held
                    q = q0 + [0.0, 0.0, 3e-3 * min(el / 0.3, 1.0), 0.0, 0.0, 0.0]
                    return {"servo_jp": {"Goal": list(q), "Velocity": [0.0] * 6}}

                back = {"servo_cp": {"Goal": {"Rotation": R, "Translation": list(p0)}}}
                phase("cp", 0.5, press_cp)
                phase("release", 0.3, lambda el: back)
                phase("jp", 0.5, press_jp)
                phase("hold", 0.3, lambda el: {"hold": ""})
                phase("silent", 0.6, None)
            except Exception as exc:  # noqa: BLE001 - reported by the test
                errors.append(exc)
            finally:
                c.close()
                log.append(("datagrams", None, c.datagrams))

        thread = threading.Thread(target=client, daemon=True)
        thread.start()
        session.run(CRTKDriver(_times(3.0), service, service.start))
        thread.join(JOIN)
    assert not thread.is_alive() and not errors
    datagrams = log.pop()[2]
    # the streamer's shapes: one command per datagram, each fits the streamer's buffer
    assert all(len(d) <= BUFFER for d in datagrams)
    names = {n for _, n, _ in log}
    assert names == READS

    def series(phase, name):
        return [p for ph, n, p in log if ph == phase and n == name]

    for pressed in ("cp", "jp"):  # the press's force comes back in measured_cf
        forces = [p["Force"][2] for p in series(pressed, "measured_cf")]
        assert max(forces) > 0.1  # [N] achieved 0.18 (cp) and 0.15 (jp)
    released = [p["Force"][2] for p in series("release", "measured_cf")]
    assert abs(released[-1]) < 0.02  # [N] back above the tissue (achieved 4e-4)
    # hold: the set-point stays where it was, and the arm with it, but for the servo's lag
    # catching up (more when a busy machine's session is behind the client's wall clock)
    q_held = np.array([p["Position"] for p in series("hold", "setpoint_js")])
    assert np.ptp(q_held[1:], axis=0).max() == 0.0
    held = np.array([p["Position"]["Translation"] for p in series("hold", "measured_cp")])
    assert np.max(np.linalg.norm(held - held[0], axis=1)) <= 1e-4  # [m] achieved 4e-6..5.3e-5
    # the halt is sent: the stream goes on after 0.2 s of silence, saying PAUSED
    states = series("silent", "operating_state")
    paused = [s["State"] == "PAUSED" for s in states]
    assert states[0]["State"] == "ENABLED" and all(paused[paused.index(True) :])
    assert sum(paused) >= 20  # [ticks] 0.4 s of wall clock: 70-400 ticks on a busy machine
    assert states[-1]["tissuesim"]["State"] == "halted"
    last = series("jp", "operating_state")[-1]
    assert last["State"] == "ENABLED" and last["tissuesim"]["State"] == "following"
    js = series("jp", "measured_js")[-1]
    assert len(js["Name"]) == len(js["Position"]) == len(js["Effort"]) == 6
    stamps = [p["Timestamp"] for p in series("jp", "measured_js")]
    assert np.all(np.diff(stamps) > 0)
    # the silence's halt; a client thread starved of the GIL on a busy machine may have
    # caused others before, each resumed by its next command
    assert bridge.counts["watchdog_halts"] == bridge.counts["resumed"] + 1
    assert bridge.rejected == 0
    assert _accounted(bridge)


# ---------------------------------------------------------------------- fuzz
def _dvrk(kind: str, values) -> bytes:
    """A command in the dVRK's shapes (the test's own encoder, from the streamer's docs)."""
    v = list(values)
    if kind == "servo_cp":
        message = {
            "servo_cp": {
                "Goal": {"Rotation": [[1, 0, 0], [0, 1, 0], [0, 0, 1]], "Translation": v[:3]}
            }
        }
    elif kind == "servo_jp":
        message = {"servo_jp": {"Goal": v}}
    elif kind == "servo_cf":
        message = {"servo_cf": {"Force": v}}
    else:
        message = {"hold": ""}
    return json.dumps(message).encode()


anything = st.floats(allow_nan=True, allow_infinity=True)  # json.dumps writes NaN, Infinity
json_values = st.recursive(
    st.none() | st.booleans() | st.integers() | st.floats() | st.text(max_size=10),
    lambda inner: (
        st.lists(inner, max_size=6) | st.dictionaries(st.text(max_size=10), inner, max_size=4)
    ),
    max_leaves=20,
)
names = st.sampled_from(["servo_cp", "servo_jp", "servo_cf", "hold", "move_jp", "servo_JP", ""])
hostile = st.one_of(
    st.binary(max_size=1100),  # noise
    st.builds(lambda v: json.dumps(v).encode(), json_values),  # any JSON
    st.builds(lambda k, v: json.dumps({k: v}).encode(), names, json_values),  # any payload
    st.builds(
        lambda k, n, x: json.dumps({k: {"Goal": [x] * n, "Force": [x] * n}}).encode(),
        names,
        st.integers(0, 8),
        anything,
    ),  # wrong lengths, NaN, inf
    st.builds(
        lambda k, x: _dvrk(k, (x,) * 6),
        st.sampled_from(["servo_cp", "servo_jp", "servo_cf"]),
        anything,
    ),  # the right shape, any value
    st.builds(
        lambda b, i, x: b[:i] + bytes([b[i] ^ x]) + b[i + 1 :],
        st.just(_dvrk("servo_cp", (0.0, 0.0, -0.08))),
        st.integers(0, 40),
        st.integers(1, 255),
    ),  # one byte flipped
    st.builds(
        lambda a, b: a[:-1] + b", " + b[1:],
        st.builds(_dvrk, names, st.just((0.0,) * 6)),
        st.builds(_dvrk, names, st.just((0.0,) * 6)),
    ),  # several keys
    st.just(b'{"hold": "' + b" " * 2000 + b'"}'),  # oversized
)

DEPTH = 0.001  # [m] the "measured depth" of the fuzz (the box's floor below the surface)


@settings(
    derandomize=True,
    database=None,
    max_examples=25,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow],
)
@given(
    st.lists(st.tuples(st.integers(1, 50), command), min_size=5, max_size=30),
    st.lists(st.tuples(st.integers(1, 50), hostile), max_size=30),
)
def test_no_json_datagram_raises_leaves_the_limits_or_stops_the_state_stream(stream, noise):
    """A dVRK client streams commands near the workspace's edge and, from the same address
    (a spoofed peer: the worst case), hostile datagrams."""
    session = _session(nodes=2)
    box = (0.002, 0.002, DEPTH, 0.002)
    by_tick: dict[int, list[bytes]] = {}
    for k, (kind, values) in sorted(stream, key=lambda e: e[0]):
        by_tick.setdefault(k, []).append(_dvrk(kind, values))
    for k, data in noise:
        by_tick.setdefault(k, []).append(data)
    reads: list[tuple[int, str]] = []
    with (
        Bridge(BridgeLimits(realtime=False, box=box), wire=DvrkJson()) as bridge,
        socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as client,
    ):
        client.bind(("127.0.0.1", 0))
        client.setblocking(False)
        service = PSMBridge(bridge)
        accepted = _spy_on_accepted(bridge)

        def controller(psm, k):
            for data in by_tick.get(k, []):
                client.sendto(data, bridge.address)
            service(psm, k)
            while True:  # loopback delivers at once: this tick's state, if paired
                try:
                    data = client.recv(4096)
                except BlockingIOError:
                    break
                reads.extend((k, name) for name in json.loads(data))

        rec = session.run(CRTKDriver(_times(0.06), controller, service.start))
        assert bridge.counts["received"] == len(stream) + len(noise)
        assert _accounted(bridge)
    lo, hi = np.array([-box[0], -box[1], -DEPTH]), np.array([box[0], box[1], box[3]])
    for cmd in accepted:  # nothing non-finite or mis-shaped was applied (ranges: below)
        v = np.array(cmd.values)
        assert v.shape == (6,) and np.all(np.isfinite(v))
    _assert_within_limits(session, rec, accepted, lo, hi)
    margin = 1e-4  # [m] a force command may overrun the box by one tick before it halts
    assert rec["depth_m"].max() <= DEPTH + margin  # never beyond the measured depth
    # the state stream: from the pairing on, every tick the five read commands
    if bridge.connected:
        first = reads[0][0]
        ticks = len(_times(0.06)) - 1
        per_tick = {k: sorted(n for kk, n in reads if kk == k) for k in range(first, ticks + 1)}
        assert all(v == sorted(READS) for v in per_tick.values())
        assert bridge.counts["states_sent"] == ticks - first + 1
    else:
        assert reads == []


def test_each_refusal_is_named():
    wire = DvrkJson()
    cases = {
        b'{"servo_jp": {"Goal": [0, 0, 0.08, 0, 0]}}': "shape",
        b'{"servo_jp": {"Goal": [NaN, 0, 0.08, 0, 0, 0]}}': "non_finite",
        b'{"servo_cf": {"Force": [1e999, 0, 0, 0, 0, 0]}}': "non_finite",
        b'{"servo_cp": {"Goal": {"Translation": [0, 0, "x"]}}}': "malformed",
        b'{"servo_cp": {"Goal": {"Rotation": [[1, 0, 0]], "Translation": [0, 0, 0]}}}': "shape",
        b'{"move_jp": {"Goal": [0, 0, 0.08, 0, 0, 0]}}': "unknown_command",
        b'{"hold": "", "servo_jv": {}}': "unknown_command",
        b'{"hold": 3}': "malformed",
        b'{"hold": ""': "malformed",
        b"[]": "malformed",
        b"\xff\xfe\x00": "malformed",
        b"[" * 1000: "malformed",
    }
    assert {data: wire.decode(data) for data in cases} == cases
    both = wire.decode(b'{"servo_jp": {"Goal": [0, 0, 0.08, 0, 0, 0]}, "hold": ""}')
    assert [c.kind for c in both] == ["servo_jp", "hold"]  # in order: the last one stands
    (cp,) = wire.decode(b'{"servo_cp": {"Goal": {"Translation": [1, 2, 3]}}}')
    assert cp.values == (1.0, 2.0, 3.0, 0.0, 0.0, 0.0) and cp.seq is None
    (handle,) = DvrkJson(master=True).decode(b'{"servo_cp": {"Goal": {"Translation": [0, 0, -1]}}}')
    assert handle.kind == "master"


def test_a_state_that_is_not_finite_is_sent_as_null_and_not_valid():
    from tissuesim.teleop.packets import State

    state = State(
        "following",
        1,
        1,
        0.1,
        (0.0, 0.0, math.nan),
        (0.0, 0.0, math.inf),
        (0.0,) * 6,
        (0.0, 0.0, 0.0),
        0,
    )
    datagrams = DvrkJson(master=True).encode(state)

    def refuse(name):
        raise ValueError(name)

    messages = [json.loads(d, parse_constant=refuse) for d in datagrams]  # strict JSON
    cp = messages[0]["measured_cp"]
    assert cp["Position"]["Translation"][2] is None and cp["Valid"] is False
    assert messages[-1]["operating_state"]["Valid"] is True
