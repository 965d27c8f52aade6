"""Benchmark the teleoperation loop: latency from a master command to the force returned, and
the UDP bridge's state stream under a flood.

Latency (``--only latency``). For each architecture (direct, model-mediated, passive) and
tissue grid (32 x 32 and 64 x 64 by default), one teleoperated palpation of the MuJoCo PSM
(the operator model presses the study's 4 mm, no channel delay). Latency of tick ``j``: wall
time from the moment the master sends its command (in tick ``j``) to the moment it has the
force measured after the physics step that command drove (in tick ``j + 1``): the slave's
servo command, ``mj_step`` with the tissue, the session's read-outs, and the master's share
of the next tick. Reported in
microseconds, median and p99, beside the session's own per-step wall time and, as the peer,
a plain palpation (:mod:`tissuesim.palpation`, planned arm, no teleoperation) on the same
grid. Goal: p99 <= 1 ms on one core for 32 x 32 (the dVRK's teleoperation rate, 1 kHz).

Command to force over UDP (``--only serve``). ``tissuesim serve``'s service (the MuJoCo PSM
on a 16 x 16 tissue behind :class:`~tissuesim.teleop.psm_service.PSMBridge`, paced to the wall
clock) and a client in a separate process on 127.0.0.1 streaming ``servo_cp`` at 1 kHz (a
2 mm press and release), once per wire format in the same run: binary, then dvrk-json.
Latency of command ``n``, at the client (wall clock): from sending it to receiving the force
measured after the physics step it drove (the state of the tick after the one that
acknowledges ``n``: the binary packet's ``ack``; in JSON, which has no sequence numbers, the
``operating_state`` ``tissuesim.Ack`` that counts the accepted datagrams, then the next
tick's ``measured_cf``). It includes the wait for the next tick (0-1 ms, the service reads
at the start of its tick) and one tick. Median and p99 [us].

Flood (``--only flood``). An external master over the UDP bridge (``--operator udp``: the
bridge, :class:`~tissuesim.teleop.udp_master.UDPMaster`, the loop and the slave, paced to the
wall clock) and a client in a separate process on 127.0.0.1 pressing, holding and releasing
at 1 kHz. For each wire format (binary, dvrk-json) two sessions in the same run: the client
alone (the peer), then the client plus a flood of ``--flood-rate`` datagrams per second
(default 50 000; the rate achieved is recorded) from its own socket (the worst case: a
sender the bridge cannot tell from its peer), half random bytes, half well-formed commands
that cost the bridge the most: binary master commands in range with random sequence numbers,
JSON master commands (which have no sequence to refuse) beyond the handle's travel, so that
each is parsed and range-checked. Measured at the bridge:
how late each state packet leaves after the scheduled start of its tick (the pacer's
schedule; a loop more than 10 ms behind slips, and its slips and the time lost are recorded
beside). The slave is the lumped shaft axis by default (``--flood-slave psm`` for the MuJoCo
PSM). Goal: at least 99 % within 2 ms, none later than 20 ms. The flood is bounded in count
(rate x seconds) and in time (it stops by itself at its deadline), and goes to 127.0.0.1
only.

Pinned to one core by default (``--core``; numba on one thread; the clients of the serve
and flood parts go to another core when there is one). Prints and saves JSON. A smoke run:
``--only serve --serve-seconds 0.5`` or ``--only flood --flood-seconds 0.5 --flood-rate 1000``
(writes to ``--out``).
"""

import argparse
import contextlib
import os

os.environ.setdefault("NUMBA_NUM_THREADS", "1")

import json  # noqa: E402
import multiprocessing  # noqa: E402
import random  # noqa: E402
import socket  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

from tissuesim import library  # noqa: E402
from tissuesim.machine import describe as describe_machine  # noqa: E402
from tissuesim.outputs import write_json  # noqa: E402

OUT = Path(__file__).resolve().parent / "results" / "bench_teleop.json"
ARCHITECTURES = ("direct", "model", "passive")
TISSUE = "phase2-15-chicken-breast"
LOCALHOST = "127.0.0.1"
FLOOD_RATE = 50_000  # [datagrams/s]
FLOOD_SECONDS = 3.0  # [s] of flood per session
LATE = 2e-3  # [s] a state packet within this of its tick is on time (goal: 99 %)
WORST = 20e-3  # [s] no state packet later than this (goal)
SERVE_SECONDS = 2.0  # [s] of servo_cp per serve session


def _us(values) -> dict:
    v = np.asarray(values, dtype=float)
    v = v[np.isfinite(v)]
    return {
        "median": 1e6 * float(np.median(v)),
        "p99": 1e6 * float(np.percentile(v, 99)),
        "max": 1e6 * float(v.max()),
        "samples": int(v.size),
    }


def bench_teleop(architecture: str, nodes: int, duration: float) -> dict:
    from tissuesim.teleop.experiment import Setup, run_scene

    params = library.get(TISSUE).model_params()
    setup = Setup(params, architecture, duration=duration)
    t0 = time.perf_counter()
    loop, rec = run_scene(setup, nodes, timing=True)
    wall = time.perf_counter() - t0
    return {
        "architecture": architecture,
        "grid": [nodes, nodes],
        "latency_us": _us(loop.trace.latency_s),
        "session_step_us": _us(rec.step_seconds),
        "real_time_factor": rec.real_time_factor,
        "wall_s": wall,
        "peak_force_N": float(np.max(rec["arm_force_N"])),
    }


def bench_peer(nodes: int, duration: float) -> dict:
    """The plain palpation (planned PSM, no teleoperation) on the same grid."""
    from tissuesim.palpation import Palpation, palpate
    from tissuesim.protocols import ramp_hold
    from tissuesim.teleop.experiment import Setup, scene_spec

    spec, specific = scene_spec(Setup(library.get(TISSUE).model_params()), nodes)
    rate = 4e-3
    history = ramp_hold(4e-3, rate, max(duration - 4e-3 / rate, 0.0), 1e-3)
    rec = palpate(Palpation(spec, specific, history))
    return {
        "grid": [nodes, nodes],
        "session_step_us": _us(rec.step_seconds),
        "real_time_factor": rec.real_time_factor,
    }


# ------------------------------------------------------------------------------- flood
FORMATS = ("binary", "dvrk-json")


def _json(message: dict) -> bytes:
    return json.dumps(message, separators=(",", ":")).encode()


def _encode_master(fmt: str, seq: int, travel: float) -> bytes:
    """A master command: the handle ``travel`` [m] deep (binary: numbered ``seq``; JSON: the
    handle's position as servo_cp, docs/teleop.md section 7)."""
    if fmt == "dvrk-json":
        return _json({"servo_cp": {"Goal": {"Translation": [0.0, 0.0, -travel]}}})
    from tissuesim.teleop.packets import encode_command

    return encode_command("master", seq, (0.0, 0.0, -travel, 0.0, 0.0, 0.0))


def _flood_pool(fmt: str, rng: random.Random, n: int) -> list[bytes]:
    """``n`` hostile datagrams: half random bytes (0-200 long), half well-formed master
    commands that are judged in full and refused (binary: random sequence numbers; JSON:
    beyond the 0.25 m travel)."""
    pool = []
    for i in range(n):
        if i % 2:
            pool.append(rng.randbytes(rng.randrange(0, 200)))
        elif fmt == "dvrk-json":
            pool.append(_encode_master(fmt, 0, rng.uniform(0.3, 1.0)))
        else:
            pool.append(_encode_master(fmt, rng.getrandbits(32), rng.uniform(0.0, 0.2)))
    return pool


def _halted(fmt: str, data: bytes) -> bool:
    """Whether a state datagram says halted."""
    if fmt == "dvrk-json":
        return data.startswith(b'{"operating_state"') and b'"PAUSED"' in data
    return len(data) > 5 and data[5] == 2


def _travel(t: float) -> float:
    """[m] the client's handle: press 0.12 m in 0.5 s (4 mm x 30 at the slave), hold, release
    from 2.5 s."""
    if t < 0.5:
        return 0.24 * t
    if t < 2.5:
        return 0.12
    return max(0.12 - 0.24 * (t - 2.5), 0.0)


def _client(address, fmt: str, seconds: float, rate: float, seed: int, core, queue) -> None:
    """The external master (and, with ``rate`` > 0, the flood): sends to ``address`` on
    127.0.0.1 only, at most ``rate x seconds`` flood datagrams, and stops at its deadline."""
    if address[0] != LOCALHOST:
        raise SystemExit("the flood goes to 127.0.0.1 only")
    if core is not None:
        os.sched_setaffinity(0, {core})
    rng = random.Random(seed)
    pool = _flood_pool(fmt, rng, 4096) if rate > 0 else []
    budget = int(rate * seconds)  # the flood's bound in count
    per_tick = int(round(rate * 1e-3))
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind((LOCALHOST, 0))
    sock.setblocking(False)
    queue.put("ready")
    seq = flooded = states = halted = 0
    start_by = time.perf_counter() + 60.0  # the loop starts after its scene is built
    while states == 0 and time.perf_counter() < start_by:
        seq += 1  # at rest until the first state packet says the loop runs
        sock.sendto(_encode_master(fmt, seq, 0.0), address)
        time.sleep(1e-3)
        try:
            sock.recv(2048)
            states = 1
        except (BlockingIOError, InterruptedError):
            pass
    t0 = time.perf_counter()
    deadline = t0 + seconds  # the bound in time
    tick = t0
    while (now := time.perf_counter()) < deadline:
        seq += 1
        sock.sendto(_encode_master(fmt, seq, _travel(now - t0)), address)
        n = min(per_tick, budget - flooded)
        for i in range(n):
            try:
                sock.sendto(pool[(flooded + i) % len(pool)], address)
            except OSError:  # a full send buffer: the flood is best effort
                pass
        flooded += n
        for _ in range(64):  # the state packets that came (bounded)
            try:
                data = sock.recv(2048)
            except (BlockingIOError, InterruptedError):
                break
            states += 1
            halted += _halted(fmt, data)
        tick += 1e-3
        time.sleep(max(0.0, tick - time.perf_counter()))
    sock.close()
    queue.put(
        {
            "commands_sent": seq,
            "flood_sent": flooded,
            "states_received": states,
            "halted_states_received": halted,
            "client_seconds": time.perf_counter() - t0,
        }
    )


# ------------------------------------------------------------- command to force (serve)
PRESS = 2e-3  # [m] the serve client's press below its start (1.5 mm into the tissue)


def _press(t: float) -> float:
    """[m] the serve client's depth below its start: down in 0.5 s, held, up from 1 s."""
    return PRESS * min(t / 0.5, 1.0, max(0.0, (1.5 - t) / 0.5))


def _servo_cp(fmt: str, seq: int, p) -> bytes:
    if fmt == "dvrk-json":
        return _json({"servo_cp": {"Goal": {"Translation": [float(v) for v in p]}}})
    from tissuesim.teleop.packets import encode_command

    return encode_command("servo_cp", seq, (*p, 0.0, 0.0, 0.0))


def _hold(fmt: str, seq: int) -> bytes:
    if fmt == "dvrk-json":
        return _json({"hold": ""})
    from tissuesim.teleop.packets import encode_command

    return encode_command("hold", seq)


def _read_state(fmt: str, data: bytes):
    """``(kind, time, ack, tip)`` of a state datagram: kind ``force`` when it carries the
    measured force, ``ack`` when it says the last command applied (binary: both at once)."""
    if fmt == "dvrk-json":
        ((name, payload),) = json.loads(data).items()
        if name == "operating_state":
            return "ack", payload["Timestamp"], payload["tissuesim"]["Ack"], None
        if name == "measured_cp":
            return "tip", payload["Timestamp"], None, payload["Position"]["Translation"]
        return ("force" if name == "measured_cf" else "other"), payload["Timestamp"], None, None
    from tissuesim.teleop.packets import decode_state

    st = decode_state(data)
    return "both", st.time, st.ack, st.tip


def _serve_client(address, fmt: str, seconds: float, core, queue) -> None:
    """The external controller of the serve benchmark: servo_cp at 1 kHz to 127.0.0.1 only;
    each command's latency to the force its physics step measured [s]."""
    if address[0] != LOCALHOST:
        raise SystemExit("the client sends to 127.0.0.1 only")
    if core is not None:
        os.sched_setaffinity(0, {core})
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind((LOCALHOST, 0))
    sock.setblocking(False)
    queue.put("ready")
    seq, p0 = 0, None
    sent: dict[int, float] = {}  # seq -> wall time sent
    acked_at: dict[float, list[int]] = {}  # tick time -> the commands it acknowledged
    last_ack, latency = 0, []

    def drain() -> None:
        nonlocal p0, last_ack
        while True:
            try:
                data = sock.recv(4096)
            except (BlockingIOError, InterruptedError):
                return
            now = time.perf_counter()
            kind, t, ack, tip = _read_state(fmt, data)
            if tip is not None and p0 is None:
                p0 = np.array(tip)
            if kind in ("force", "both"):  # the force after the step of tick t - dt
                for n in acked_at.pop(round(t - 1e-3, 6), []):
                    latency.append(now - sent.pop(n))
            if kind in ("ack", "both") and ack > last_ack:
                acked_at[round(t, 6)] = [n for n in range(last_ack + 1, ack + 1) if n in sent]
                last_ack = ack

    start_by = time.perf_counter() + 60.0  # the service starts after its scene is built
    while p0 is None and time.perf_counter() < start_by:
        seq += 1
        sock.sendto(_hold(fmt, seq), address)
        time.sleep(1e-3)
        drain()
    t0 = tick = time.perf_counter()
    while (now := time.perf_counter()) < t0 + seconds:
        seq += 1
        sent[seq] = time.perf_counter()
        sock.sendto(_servo_cp(fmt, seq, p0 - [0.0, 0.0, _press(now - t0)]), address)
        drain()
        tick += 1e-3
        time.sleep(max(0.0, tick - time.perf_counter()))
    sock.close()
    queue.put({"commands_sent": seq, "latency_s": latency})


@contextlib.contextmanager
def _client_process(ctx, target, args):
    """A client process running ``target(*args)``, the last of which is its queue: started,
    and its "ready" read, before the block; joined (or, still alive, stopped) after."""
    proc = ctx.Process(target=target, args=args, daemon=True)
    proc.start()
    try:
        if args[-1].get(timeout=60) != "ready":
            raise RuntimeError("the client did not start")
        yield
    finally:
        proc.join(10)
        if proc.is_alive():  # ours, by its id
            proc.terminate()
            proc.join(5)


def bench_serve(fmt: str, seconds: float, nodes: int, core) -> dict:
    """One ``tissuesim serve`` session (the PSM service) in wire format ``fmt`` with the
    client streaming servo_cp; its command-to-force latency."""
    from tissuesim.drivers.teleop import CRTKDriver
    from tissuesim.session import Session
    from tissuesim.teleop.bridge import Bridge, BridgeLimits
    from tissuesim.teleop.experiment import Setup, scene_spec
    from tissuesim.teleop.psm_service import PSMBridge
    from tissuesim.teleop.streamer import wire_format

    spec, specific = scene_spec(Setup(library.get(TISSUE).model_params()), nodes)
    session = Session(spec, specific)
    times = np.arange(int(round((seconds + 0.5) / 1e-3)) + 1) * 1e-3
    ctx = multiprocessing.get_context("spawn")
    queue = ctx.Queue()
    with Bridge(BridgeLimits(watchdog=0.05), wire=wire_format(fmt)) as bridge:
        service = PSMBridge(bridge)
        with _client_process(ctx, _serve_client, (bridge.address, fmt, seconds, core, queue)):
            rec = session.run(CRTKDriver(times, service, service.start))
            client = queue.get(timeout=30)
    return {
        "format": fmt,
        "grid": [nodes, nodes],
        "command_to_force_us": _us(client["latency_s"]),
        "commands_sent": client["commands_sent"],
        "late_ticks": service.pacer.late,
        "slips": service.pacer.slips,
        "bridge_counts": dict(bridge.counts),
        "peak_force_N": float(np.max(rec["arm_force_N"])),
    }


def _lateness(late_s: np.ndarray) -> dict:
    """How late the state packets left after the start of their ticks [ms]."""
    late = late_s[np.isfinite(late_s)]
    if late.size == 0:
        return {"packets": 0}
    return {
        "packets": int(late.size),
        "within_2ms": float(np.mean(late <= LATE)),
        "median_ms": 1e3 * float(np.median(late)),
        "p99_ms": 1e3 * float(np.percentile(late, 99)),
        "max_ms": 1e3 * float(late.max()),
    }


def bench_flood(
    rate: float, seconds: float, slave: str, nodes: int, core, fmt: str = "binary"
) -> dict:
    """One external-master session over the bridge in wire format ``fmt``, with a flood of
    ``rate`` datagrams/s (0: the client alone)."""
    from tissuesim.teleop.bridge import Bridge, BridgeLimits
    from tissuesim.teleop.experiment import Setup, run_scene
    from tissuesim.teleop.loop import run_lumped
    from tissuesim.teleop.streamer import wire_format
    from tissuesim.teleop.udp_master import UDPMaster

    class TimedBridge(Bridge):
        """Stamps how late each state packet leaves after its tick's scheduled start."""

        def __init__(self, limits, ticks: int):
            super().__init__(limits, wire=wire_format(fmt, master=True))
            self.late_s = np.full(ticks + 2, np.nan)
            self.pacer = None

        def send(self, t, *args, **kwargs) -> None:
            before = self.counts["states_sent"]
            super().send(t, *args, **kwargs)
            k = int(round(t / 1e-3))
            start = self.pacer.start_of(k)
            if self.counts["states_sent"] != before and start is not None:
                self.late_s[k] = time.perf_counter() - start

    from tissuesim.teleop.slave import LumpedSlave

    params = library.get(TISSUE).model_params()
    setup = Setup(params, "direct", duration=seconds + 0.5)
    warm = LumpedSlave(params, setup.dt)  # the element's first step compiles it (numba):
    warm.command(1e-3)  # before the clock runs, not in the session's second tick
    warm.step()
    ctx = multiprocessing.get_context("spawn")
    queue = ctx.Queue()
    with TimedBridge(BridgeLimits(watchdog=0.05), setup.steps) as bridge:
        assert bridge.address[0] == LOCALHOST
        master = UDPMaster(bridge, setup.device, setup.dt)
        bridge.pacer = master.pacer
        args = (bridge.address, fmt, seconds, rate, 20261221, core, queue)
        with _client_process(ctx, _client, args):
            if slave == "psm":
                loop, _ = run_scene(setup, nodes, master=master)
            else:
                loop = setup.loop(master)
                run_lumped(loop, setup.tissue, stop_when_done=False)
            client = queue.get(timeout=30)
    lateness = _lateness(bridge.late_s)
    return {
        "flood_rate_per_s": rate,
        "format": fmt,
        "slave": slave,
        "grid": [nodes, nodes] if slave == "psm" else None,
        "lateness": lateness,
        "goal_met": lateness.get("packets", 0) > 0
        and lateness["within_2ms"] >= 0.99
        and lateness["max_ms"] <= 1e3 * WORST,
        "late_ticks": master.pacer.late,
        "slips": master.pacer.slips,
        "slipped_s": master.pacer.slipped,
        "ticks": int(loop.trace.t.size - 1),
        "flood_achieved_per_s": client["flood_sent"] / client["client_seconds"],
        "client": client,
        "bridge_counts": dict(bridge.counts),
        "peak_slave_depth_mm": 1e3 * float(np.max(loop.trace["slave_depth_m"])),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--out", type=Path, default=OUT, help=f"JSON result (default {OUT})")
    parser.add_argument(
        "--grids", type=int, nargs="+", default=[32, 64], help="nodes per side (default 32 64)"
    )
    parser.add_argument(
        "--duration", type=float, default=3.0, help="simulated seconds per run (default 3)"
    )
    parser.add_argument(
        "--core",
        type=int,
        default=None,
        help="CPU to pin to (default: the first allowed; -1: none)",
    )
    parser.add_argument(
        "--only",
        choices=["latency", "serve", "flood"],
        default=None,
        help="one part (default: all three)",
    )
    parser.add_argument(
        "--serve-seconds",
        type=float,
        default=SERVE_SECONDS,
        help=f"length of each serve session [s] (default {SERVE_SECONDS:g})",
    )
    parser.add_argument(
        "--flood-rate",
        type=float,
        default=FLOOD_RATE,
        help=f"flood datagrams per second (default {FLOOD_RATE})",
    )
    parser.add_argument(
        "--flood-seconds",
        type=float,
        default=FLOOD_SECONDS,
        help=f"length of each flood session [s] (default {FLOOD_SECONDS:g})",
    )
    parser.add_argument(
        "--flood-slave",
        choices=["psm", "lumped"],
        default="lumped",
        help="the slave of the flood sessions: the lumped shaft axis (default: the bridge's "
        "own work is what is measured) or the MuJoCo PSM, 16 x 16",
    )
    args = parser.parse_args()
    if not (0 < args.flood_rate <= 200_000 and 0 < args.flood_seconds <= 30):
        parser.error("--flood-rate must be 0..200000 /s and --flood-seconds 0..30 s")
    if not 0 < args.serve_seconds <= 30:
        parser.error("--serve-seconds must be 0..30 s")
    pinned = other = None
    if args.core != -1 and hasattr(os, "sched_setaffinity"):
        allowed = sorted(os.sched_getaffinity(0))
        pinned = args.core if args.core is not None else allowed[0]
        other = next((c for c in allowed if c != pinned), None)
        os.sched_setaffinity(0, {pinned})
    runs, peers, floods, serves = [], [], [], []
    for fmt in FORMATS if args.only in (None, "serve") else ():
        r = bench_serve(fmt, args.serve_seconds, 16, other)
        serves.append(r)
        lat = r["command_to_force_us"]
        print(
            f"serve {fmt:9s}: command to force median {lat['median']:7.1f} us, "
            f"p99 {lat['p99']:7.1f} us ({lat['samples']} commands), "
            f"{r['slips']} slips"
        )
    flood_runs = [(f, r) for f in FORMATS for r in (0.0, args.flood_rate)]  # alone, flooded
    for fmt, rate in flood_runs if args.only in (None, "flood") else []:
        r = bench_flood(rate, args.flood_seconds, args.flood_slave, 16, other, fmt)
        floods.append(r)
        lat, c = r["lateness"], r["bridge_counts"]
        nan = float("nan")
        p99, worst = lat.get("p99_ms", nan), lat.get("max_ms", nan)
        print(
            f"flood {fmt:9s} {rate:8.0f}/s: {lat.get('packets', 0)} state packets, "
            f"{100 * lat.get('within_2ms', 0):.2f} % within 2 ms, p99 {p99:.3f} ms, "
            f"max {worst:.3f} ms; dropped {c.get('dropped', 0)} of {c.get('received', 0)}; "
            f"{r['slips']} slips ({r['slipped_s']:.3f} s), flood achieved "
            f"{r['flood_achieved_per_s']:.0f}/s"
        )
    for nodes in args.grids if args.only in (None, "latency") else []:
        peers.append(bench_peer(nodes, args.duration))
        for arch in ARCHITECTURES:
            r = bench_teleop(arch, nodes, args.duration)
            runs.append(r)
            lat = r["latency_us"]
            print(
                f"{arch:8s} {nodes:3d}x{nodes:<3d} latency median {lat['median']:7.1f} us, "
                f"p99 {lat['p99']:7.1f} us; real time x{r['real_time_factor']:.2f}"
            )
    goal = [r for r in runs if r["grid"] == [32, 32]]
    result = {
        "benchmark": "bench_teleop",
        "machine": describe_machine(),
        "pinned_core": pinned,
        "tissue": TISSUE,
        "duration_s": args.duration,
        "latency_definition": "master command sent -> force from the physics step it drove, "
        "available to the master (no channel delay)",
        "goal": "p99 <= 1000 us at 32 x 32 on one core",
        "goal_met": bool(goal) and all(r["latency_us"]["p99"] <= 1000.0 for r in goal),
        "runs": runs,
        "peer_palpation": peers,
        "flood_goal": "under the flood, >= 99 % of state packets within 2 ms of their tick, "
        "none later than 20 ms",
        "flood": floods,
        "serve_definition": "servo_cp sent by the client -> the force measured after the "
        "physics step it drove, received by the client (wall clock, 127.0.0.1)",
        "serve": serves,
    }
    write_json(args.out, result)
    print(f"-> {args.out}")


if __name__ == "__main__":
    main()
