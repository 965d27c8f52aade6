"""``tissuesim serve``: the simulated PSM on a tissue as a 1 kHz UDP service for an external
controller (servo_cp, servo_jp, servo_cf, hold in; its joints, pose and force out)."""

import sys

from tissuesim import library, plotting, rerun_log
from tissuesim.cli import output_options
from tissuesim.errors import ParameterError, ValidityError
from tissuesim.outputs import dumps_json, write_csv
from tissuesim.units import parse_quantity

DEFAULTS = {
    "tissue": "phase2-15-chicken-breast",
    "grid": 16,
    "bind": "127.0.0.1",
    "port": 0,
    "watchdog": "50ms",
    "duration": "30s",
    "format": "binary",
}
MAX_DURATION = 600.0  # [s] longest service (as tissuesim teleop's real-time sessions)


def add_parser(sub) -> None:
    from tissuesim.teleop.streamer import FORMATS

    p = sub.add_parser(
        "serve",
        help="the simulated PSM on a tissue as a 1 kHz UDP service (binary or the dVRK "
        "socket streamer's JSON)",
        description="Serve the MuJoCo PSM pressing a tissue to an external controller over "
        "UDP at 1 kHz, paced to the wall clock: it sends servo_cp, servo_jp, servo_cf or hold "
        "and receives every tick the arm's joints, contact point and tool force, either as "
        "tissuesim's binary packets or as the dVRK socket streamer's JSON with CRTK names "
        "(--format dvrk-json: measured_js, setpoint_js, measured_cp, measured_cf, "
        "operating_state). Every command is checked (workspace box, the tissue's measured "
        "depth, joint limits, speed, force) and the arm holds after --watchdog of silence. "
        "The whole teleoperation slave side (scaling, channel, architecture) is 'tissuesim "
        "teleop --operator udp', in the same formats. See docs/teleop.md section 7.",
    )
    p.add_argument(
        "--format", choices=list(FORMATS), help=f"wire format (default {DEFAULTS['format']})"
    )
    p.add_argument("--tissue", help=f"library entry (default {DEFAULTS['tissue']})")
    p.add_argument(
        "--force",
        action="store_true",
        help="serve a tissue marked unusable, and let the arm go beyond the "
        "tissue's measured depth (never beyond the workspace box or the tissue's "
        "thickness; default off)",
    )
    p.add_argument(
        "--grid", type=int, help=f"tissue nodes per side, 2..128 (default {DEFAULTS['grid']})"
    )
    p.add_argument(
        "--duration",
        help=f"how long to serve (default {DEFAULTS['duration']}, at most {MAX_DURATION:g} s)",
    )
    p.add_argument("--bind", help=f"address to listen on (default {DEFAULTS['bind']})")
    p.add_argument("--port", type=int, help="UDP port, 0: any free one (default 0)")
    p.add_argument(
        "--watchdog", help=f"silence after which the arm holds (default {DEFAULTS['watchdog']})"
    )
    output_options.add_output_args(
        p,
        "serve",
        csv="time_s and the session's read-outs (depths, forces, tip, joints)",
        plot="optional",
        rerun="off",
    )
    p.set_defaults(run=run)


def _opt(args, name):
    value = getattr(args, name)
    return DEFAULTS[name] if value is None else value


def _seconds(args, name: str) -> float:
    text = _opt(args, name)
    value = parse_quantity(text, "time", f"--{name}")
    if not value > 0:
        raise ParameterError(name, f"--{name} must be > 0, got {text!r}")
    return value


def run(args) -> int:
    from tissuesim.teleop.bridge import Bridge, BridgeLimits
    from tissuesim.teleop.limits import WORKSPACE_BOX, depth_limit
    from tissuesim.teleop.streamer import wire_format

    entry = library.get(_opt(args, "tissue"), force=args.force)
    params = entry.model_params()
    nodes = _opt(args, "grid")
    if not 2 <= nodes <= 128:
        raise ParameterError("grid", f"--grid must be 2..128 nodes a side, got {nodes}")
    duration = _seconds(args, "duration")
    if duration > MAX_DURATION:
        raise ValidityError(f"--duration must be at most {MAX_DURATION:g} s, got {duration:g} s")
    watchdog = _seconds(args, "watchdog")
    depth = depth_limit(entry.validity, args.force)
    hx, hy, _, above = WORKSPACE_BOX
    limits = BridgeLimits(
        host=_opt(args, "bind"),
        port=_opt(args, "port"),
        watchdog=watchdog,
        box=(hx, hy, depth, above),
    )
    outs = output_options.outputs(args)
    wire = wire_format(_opt(args, "format"))
    with Bridge(limits, wire=wire) as bridge:
        return _serve(args, entry, params, nodes, duration, bridge, outs)


def _serve(args, entry, params, nodes, duration, bridge, outs) -> int:
    import numpy as np

    from tissuesim.drivers.teleop import CRTKDriver
    from tissuesim.session import Session
    from tissuesim.teleop.experiment import Setup, scene_spec
    from tissuesim.teleop.psm_service import PSMBridge

    spec, specific = scene_spec(Setup(params), nodes)
    session = Session(spec, specific)
    service = PSMBridge(bridge)
    steps = int(round(duration / session.timestep))
    times = np.arange(steps + 1) * session.timestep
    host, port = bridge.address
    meta = {"tissue": entry.name, "source": entry.source, "format": bridge.wire.name}
    with outs.session() as tx:
        print(
            f"tissuesim serve: the PSM on udp://{host}:{port} for {duration:g} s, "
            f"{bridge.wire.name} (docs/teleop.md section 7)",
            file=sys.stderr,
        )
        with rerun_log.Recorder(outs.rerun, "serve", meta, tx) as log:
            rec = session.run(
                CRTKDriver(times, service, service.start), stream=output_options.streamer(log)
            )
            log.palpation(rec)
        write_csv(tx.reserve(outs.csv), rec.table())
        if outs.plot is not None:
            plotting.plot_service(
                tx.reserve(outs.plot),
                rec.t,
                rec["depth_m"],
                rec["arm_force_N"],
                f"tissuesim serve: {entry.name}",
            )
    c = bridge.counts
    box = bridge.limits.box
    summary = {
        "tissue": entry.name,
        "source": entry.source,
        "format": bridge.wire.name,
        "address": [host, port],
        "outcome": "served" if bridge.connected else "no client connected",
        "connected": bridge.connected,
        "duration_s": duration,
        "grid_nodes": nodes,
        "workspace_box_m": {
            "half_x": box[0],
            "half_y": box[1],
            "depth": box[2],
            "above": box[3],
        },
        "counts": dict(c),
        "limits": dict(service.guard.counts),  # the set-point's cuts (docs/teleop.md 7)
        "rejected": bridge.rejected,
        "watchdog_halts_s": service.halts,
        "peak_force_N": float(np.max(rec["arm_force_N"])),
        "deepest_m": float(np.max(rec["depth_m"])),
        "csv": str(outs.csv),
        "plot": None if outs.plot is None else str(outs.plot),
        "rerun": str(outs.rerun.path) if outs.rerun.path else outs.rerun.mode,
    }
    if args.json:
        print(dumps_json(summary))
    elif not bridge.connected:
        print(
            f"{entry.name}: no client connected to udp://{host}:{port} in {duration:g} s "
            f"({c['received']} datagrams, none accepted); the arm stayed where it "
            f"was -> {outs.csv}"
        )
    else:
        print(
            f"{entry.name}: served {c['accepted']} commands ({bridge.rejected} refused, "
            f"{c['watchdog_halts']} watchdog halts); deepest {1e3 * summary['deepest_m']:.4g}"
            f" mm, peak force {summary['peak_force_N']:.4g} N -> {outs.csv}"
        )
    return 0
