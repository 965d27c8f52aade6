"""``tissuesim teleop``: teleoperated palpation with force feedback (thesis chapter 6)."""

import math
import sys
from dataclasses import replace

import numpy as np

from tissuesim import library, rerun_log
from tissuesim.cli import common
from tissuesim.errors import OptionError, ParameterError, ValidityError
from tissuesim.io import dumps_json, write_csv
from tissuesim.units import parse_quantity

DEFAULT_TISSUE = "phase2-15-chicken-breast"  # Table 6.3, the Phase II real sample
DEFAULTS = {
    "architecture": "direct",
    "delay": "0ms",
    "jitter": "0ms",
    "loss": 0.0,
    "force_scale": 10.0,
    "depth_scale": 30.0,
    "intent": "depth",
    "hold": "2s",
    "cycles": 1,
    "speed": "120mm/s",
    "mode": "shaft",
    "slave": "psm",
    "grid": 16,
    "renderer": "lumped",
    "bind": "127.0.0.1",
    "port": 0,
    "watchdog": "50ms",
    "format": "binary",
    "participants": 1000,
}
TARGETS = {"depth": "4mm", "force": "5N"}
UDP_DURATION = "30s"
MAX_DURATION = 600.0  # [s] longest run (a real-time UDP session of 10 min)
OPERATOR_OPTIONS = ("intent", "target", "hold", "cycles", "speed")
UDP_OPTIONS = ("bind", "port", "watchdog", "format")
STUDY_OPTIONS = ("participants",)
NOT_IN_STUDY = (
    "architecture",
    "jitter",
    "loss",
    "operator",
    "intent",
    "target",
    "cycles",
    "speed",
    "mode",
    "renderer",
    "duration",
    "grid",
    *UDP_OPTIONS,
)


def add_parser(sub) -> None:
    from tissuesim.teleop.architectures import ARCHITECTURES

    p = sub.add_parser(
        "teleop",
        help="teleoperated palpation with force feedback: direct, model-mediated, passive "
        "(CSV, plot, rerun, JSON)",
        description="A master (the operator model, or an external one over UDP) palpates the "
        "tissue through the simulated PSM at 1 kHz: motion scaled down by --depth-scale, force "
        "scaled up by --force-scale (thesis study: x20-x50 and x10/x20), a channel with delay, "
        "jitter and loss in both directions, and one of three architectures: direct force "
        "feedback from the PSM's F/T sensor, model-mediated (the force rendered locally from "
        "the tissue's model, updated from the slave), or passive (time-domain passivity "
        "control). The slave is the MuJoCo PSM on the distributed tissue (a 30 mm flat punch "
        "over a 20 x 20 mm patch whose total force is the lumped set's) or its lumped shaft "
        "axis. --study simulates the thesis's Phase I / II matching task instead. Writes the "
        "master and slave traces; the JSON summary reports stability, passivity, force error, "
        "every cut of the slave's target (workspace box, measured depth, speed, felt force) "
        "and (--operator udp) the bridge's packet counts. See docs/teleop.md.",
    )
    p.add_argument(
        "--architecture",
        choices=list(ARCHITECTURES),
        help=f"how force comes back (default {DEFAULTS['architecture']})",
    )
    p.add_argument("--delay", help="one-way delay of each direction, 0..2s (default 0ms)")
    p.add_argument("--jitter", help="extra delay per packet, uniform 0..JITTER (default 0ms)")
    p.add_argument("--loss", type=float, help="share of packets lost, 0..0.99 (default 0)")
    p.add_argument(
        "--force-scale",
        type=float,
        help="master force per slave force (default 10; thesis x10, x20)",
    )
    p.add_argument(
        "--depth-scale",
        type=float,
        help="master travel per slave travel (default 30; thesis 20-50)",
    )
    p.add_argument(
        "--tissue",
        default=DEFAULT_TISSUE,
        help=f"library entry (default {DEFAULT_TISSUE}, Table 6.3 sample 15)",
    )
    p.add_argument(
        "--force",
        action="store_true",
        help="run a tissue marked unusable, or beyond its measured depth; lifts "
        "the slave's measured-depth and felt-force limits, never the workspace "
        "box (default off)",
    )
    p.add_argument(
        "--operator",
        choices=["model", "udp"],
        help="who holds the master: the hand model, or an external process over UDP "
        "(default model)",
    )
    op = p.add_argument_group("operator model")
    op.add_argument(
        "--intent",
        choices=["depth", "force"],
        help="press to a depth at the slave, or to a felt force (default depth)",
    )
    op.add_argument(
        "--target", help="depth at the slave (default 4mm) or felt force at the master (default 5N)"
    )
    op.add_argument("--hold", help="time held (default 2s)")
    op.add_argument("--cycles", type=int, help="press-hold-release cycles (default 1)")
    op.add_argument("--speed", help="hand speed while pressing (default 120mm/s)")
    p.add_argument(
        "--mode",
        choices=["shaft", "cartesian"],
        help="device: 1-DoF along the shaft, or 3-DoF (default shaft)",
    )
    p.add_argument(
        "--slave",
        choices=["psm", "lumped"],
        help="the MuJoCo PSM on the tissue grid, or its lumped shaft axis "
        "(default psm; lumped with --study)",
    )
    p.add_argument("--grid", type=int, help="tissue nodes per side, 2..128 (default 16)")
    p.add_argument(
        "--renderer",
        choices=["lumped", "polytopic"],
        help="model-mediated: the element engine or the thesis's TP model (default lumped)",
    )
    p.add_argument(
        "--duration",
        help=f"length of the run (default: the operator's palpation; udp: {UDP_DURATION})",
    )
    p.add_argument("--seed", type=int, default=0, help="random stream of the channels (default 0)")
    udp = p.add_argument_group("UDP bridge (--operator udp)")
    udp.add_argument("--bind", help="address to listen on (default 127.0.0.1)")
    udp.add_argument("--port", type=int, help="UDP port, 0: any free one (default 0)")
    udp.add_argument("--watchdog", help="silence after which the arm holds (default 50ms)")
    udp.add_argument(
        "--format",
        choices=["binary", "dvrk-json"],
        help="wire format: tissuesim's binary packets or the dVRK socket "
        "streamer's JSON (default binary)",
    )
    st = p.add_argument_group("simulated study")
    st.add_argument(
        "--study",
        choices=["phase1", "phase2", "both"],
        help="simulate the thesis's matching task instead (default: off)",
    )
    st.add_argument(
        "--participants", type=int, help="simulated participants, 1..100000 (default 1000)"
    )
    common.add_output_args(
        p,
        "teleop",
        csv="time_s, the session's read-outs (PSM) and the master and slave traces",
        plot="default",
        rerun="off",
    )
    p.set_defaults(run=run)


def _given(args, names) -> list[str]:
    return [n for n in names if getattr(args, n, None) is not None]


def _opt(args, name):
    value = getattr(args, name)
    return DEFAULTS[name] if value is None else value


def _quantity(args, name: str, dimension: str, default=None, low=0.0, strict=False) -> float:
    text = getattr(args, name)
    text = (default if default is not None else DEFAULTS[name]) if text is None else text
    flag = "--" + name.replace("_", "-")
    value = parse_quantity(text, dimension, flag)
    if not (value > low if strict else value >= low):
        raise ParameterError(
            name, f"{flag} must be {'>' if strict else '>='} {low:g}, got {text!r}"
        )
    return value


def _check_options(args) -> None:
    operator = args.operator or "model"
    if args.study:
        bad = _given(args, NOT_IN_STUDY)
        if bad:
            raise OptionError(f"--{bad[0].replace('_', '-')} has no effect with --study")
        for name in ("out", "rerun"):
            if getattr(args, name) is not None:
                raise OptionError(f"--{name} has no effect with --study (it prints or plots)")
    else:
        if _given(args, STUDY_OPTIONS):
            raise OptionError("--participants is read only with --study")
    if operator == "udp":
        bad = _given(args, OPERATOR_OPTIONS)
        if bad:
            raise OptionError(f"--{bad[0]} has no effect with --operator udp")
    elif _given(args, UDP_OPTIONS):
        raise OptionError(f"--{_given(args, UDP_OPTIONS)[0]} is read only with --operator udp")
    if args.renderer is not None and (args.architecture or "direct") != "model":
        raise OptionError("--renderer has no effect without --architecture model")
    if args.grid is not None and args.slave == "lumped":
        raise OptionError("--grid has no effect with --slave lumped")


def _check_scales(args) -> None:
    for name in ("depth_scale", "force_scale"):
        value = _opt(args, name)
        if not (math.isfinite(value) and 0.01 <= value <= 1000.0):
            flag = "--" + name.replace("_", "-")
            raise ParameterError(name, f"{flag} must be between 0.01 and 1000, got {value:g}")


def _setup(args, params):
    """The run's Setup, from the options (every value checked)."""
    from tissuesim.teleop.channel import MAX_DELAY, ChannelSpec
    from tissuesim.teleop.device import DeviceSpec
    from tissuesim.teleop.experiment import CLEARANCE, Setup
    from tissuesim.teleop.operator import Intent
    from tissuesim.teleop.scaling import Scaling

    _check_scales(args)
    scaling = Scaling(_opt(args, "depth_scale"), _opt(args, "force_scale"))
    loss = _opt(args, "loss")
    if not (math.isfinite(loss) and 0.0 <= loss <= 0.99):
        raise ParameterError("loss", f"--loss must be 0..0.99, got {loss}")
    delay, jitter = _quantity(args, "delay", "time"), _quantity(args, "jitter", "time")
    for name, value in (("delay", delay), ("jitter", jitter)):
        if value > MAX_DELAY:
            raise ParameterError(name, f"--{name} must be at most {MAX_DELAY:g} s, got {value:g} s")
    channel = ChannelSpec(delay, jitter, loss)
    device = DeviceSpec(mode=_opt(args, "mode"))
    intent = None
    if (args.operator or "model") == "model":
        kind = _opt(args, "intent")
        hold = _quantity(args, "hold", "time")
        speed = _quantity(args, "speed", "rate", strict=True)
        cycles = _opt(args, "cycles")
        if kind == "depth":
            depth = _quantity(args, "target", "length", TARGETS["depth"], strict=True)
            target = (CLEARANCE + depth) * scaling.depth_scale
        else:
            target = _quantity(args, "target", "force", TARGETS["force"], strict=True)
        intent = Intent(kind, target, speed, hold, release_speed=2 * speed, cycles=cycles)
    duration = None
    if args.duration is not None or args.operator == "udp":
        duration = _quantity(args, "duration", "time", UDP_DURATION, strict=True)
        if duration > MAX_DURATION:
            raise ValidityError(
                f"--duration must be at most {MAX_DURATION:g} s, got {duration:g} s"
            )
    setup = Setup(
        params,
        _opt(args, "architecture"),
        scaling,
        channel,
        device=device,
        intent=intent,
        renderer=_opt(args, "renderer"),
        seed=args.seed,
        duration=duration,
    )
    if setup.architecture == "model" and setup.renderer == "polytopic":
        from tissuesim.teleop.polytopic import PolytopicModel

        PolytopicModel(params)  # refuses a set that is not nonlinear-wiechert, before any work
    if setup.steps * setup.dt > MAX_DURATION + 1.0:
        seconds = setup.steps * setup.dt
        raise ValidityError(
            f"the palpation would last {seconds:.4g} s, more than "
            f"{MAX_DURATION:g} s (fewer --cycles, shorter --hold)"
        )
    return setup


def _check_depth(args, entry, setup) -> str:
    """Refuse a depth target beyond the tissue (or its measured depth, unless --force);
    returns the warning for a forced run."""
    if setup.intent is None or setup.intent.kind != "depth":
        return ""
    depth = setup.intent.target / setup.scaling.depth_scale - setup.clearance
    v = entry.validity
    if v is not None and v.thickness_m is not None and depth >= v.thickness_m:
        raise ValidityError(
            f"--target {depth * 1e3:.4g} mm is at or beyond the tissue's "
            f"{v.thickness_m * 1e3:.4g} mm thickness"
        )
    if v is None or depth <= v.depth_m * (1 + 1e-9):
        return ""
    what = f"depth {depth * 1e3:.4g} mm is beyond the {v.depth_m * 1e3:.4g} mm measured"
    if not args.force:
        raise ValidityError(f"{what} for tissue {entry.name!r}; use --force to run it anyway")
    return f"tissuesim teleop: warning: {what}, run anyway (--force)"


def _slave_limits(args, entry, setup):
    """Where the slave may go whatever the master asks: the workspace box, never through
    the tissue, not beyond its measured depth and not harder than the device can render
    (both lifted by --force)."""
    from tissuesim.teleop.limits import SlaveLimits, depth_limit

    depth = depth_limit(entry.validity, args.force)
    force = math.inf
    if not args.force:  # beyond the device's saturation the operator feels nothing more
        force = setup.device.force_limit / setup.scaling.force_scale
    return SlaveLimits(depth=depth, force=force)


def _limit_warnings(loop, setup, measured: bool) -> list[str]:
    """What the slave's guard and the device cut during the run, one line each."""
    lim, counts, dev = setup.limits, loop.guard.counts, setup.device
    out = []
    slowed = counts["speed_limited"]
    speed = f"{lim.speed * 1e3:.4g} mm/s"
    if n := counts["depth_limited"]:
        what = "measured depth" if measured else "workspace depth"
        asked = loop.guard.deepest_asked * 1e3
        also = f"; slowed (at most {speed}, less near the limit) in {slowed}" if slowed else ""
        out.append(
            f"the slave's target was cut to the {lim.depth * 1e3:.4g} mm {what} in {n} ticks "
            f"(the master asked for up to {asked:.4g} mm{also})"
        )
    elif slowed:
        out.append(f"the slave's target was slowed to at most {speed} deeper in {slowed} ticks")
    if n := counts["force_limited"]:
        scale = setup.scaling.force_scale
        out.append(
            f"the slave was kept from pressing deeper at {lim.force:.4g} N (the force the "
            f"device saturates at, {dev.force_limit:g} N / x{scale:g}) in {n} ticks"
        )
    if n := counts["workspace_limited"]:
        out.append(f"the slave's target was kept inside the workspace box in {n} ticks")
    if n := loop.device.saturated:
        out.append(
            f"the master's force was saturated at {dev.force_limit:g} N in {n} ticks "
            "(the operator felt no more)"
        )
    return out


def run(args) -> int:
    _check_options(args)
    entry = library.get(args.tissue, force=args.force)
    params = entry.model_params()
    if args.study:
        return _run_study(args)
    setup = _setup(args, params)
    warning = _check_depth(args, entry, setup)
    setup = replace(setup, limits=_slave_limits(args, entry, setup))
    slave = _opt(args, "slave")
    nodes = _opt(args, "grid")
    if slave == "psm" and not 2 <= nodes <= 128:
        raise ParameterError("grid", f"must be 2..128 nodes a side, got {nodes}")
    outs = common.outputs(args)
    bridge = master = None
    if args.operator == "udp":
        from tissuesim.teleop.bridge import Bridge, BridgeLimits, UDPMaster
        from tissuesim.teleop.streamer import wire_format

        watchdog = _quantity(args, "watchdog", "time", strict=True)
        port = _opt(args, "port")
        limits = BridgeLimits(host=_opt(args, "bind"), port=port, watchdog=watchdog)
        bridge = Bridge(limits, wire=wire_format(_opt(args, "format"), master=True))
        master = UDPMaster(bridge, setup.device, setup.dt)
    try:
        return _run(args, entry, setup, slave, nodes, outs, warning, bridge, master)
    finally:
        if bridge is not None:
            bridge.close()


def _run(args, entry, setup, slave, nodes, outs, warning, bridge, master) -> int:
    from tissuesim.session import terminal_progress
    from tissuesim.teleop.experiment import run_scene
    from tissuesim.teleop.loop import run_lumped
    from tissuesim.teleop.stability import assess

    meta = {
        "tissue": entry.name,
        "source": entry.source,
        "architecture": setup.architecture,
        "scaling": f"depth x{setup.scaling.depth_scale:g}, force x{setup.scaling.force_scale:g}",
        "channel": f"delay {setup.channel.delay * 1e3:g} ms, jitter {setup.channel.jitter * 1e3:g} "
        f"ms, loss {setup.channel.loss:g}",
        "slave": slave,
        "operator": args.operator or "model",
    }
    with outs.session() as tx:
        common.warn(warning)
        if bridge is not None:
            host, port = bridge.address
            seconds = setup.steps * setup.dt
            print(
                f"tissuesim teleop: listening on udp://{host}:{port} for {seconds:g} s, "
                f"{bridge.wire.name} (packets: docs/teleop.md)",
                file=sys.stderr,
            )
        with rerun_log.Recorder(outs.rerun, "teleop", meta, tx) as log:
            if slave == "psm":
                live = common.streamer(log)

                every = max(1, round(1.0 / (setup.dt * rerun_log.FRAMES_PER_SECOND)))
                every = every if outs.rerun.mode != "off" else 0  # surface frames for rerun
                loop, rec = run_scene(
                    setup,
                    nodes,
                    master=master,
                    stream=live,
                    progress=terminal_progress("teleop"),
                    frames_every=every,
                )
                log.palpation(rec)
                table = rec.table()
            else:
                loop = setup.loop(master)
                trace = run_lumped(loop, setup.tissue, stop_when_done=setup.duration is None)
                series = {c.path: trace[c.name] for c in _columns()}
                log.scalars(trace.t, series)
                table = trace.table()
        write_csv(tx.reserve(outs.csv), table)
        if outs.plot is not None:
            _plot(tx.reserve(outs.plot), loop.trace, setup, entry.name)
    result = assess(loop)
    v = entry.validity
    measured = v is not None and not args.force and setup.limits.depth == v.depth_m
    warnings = _limit_warnings(loop, setup, measured)
    no_client = bridge is not None and not bridge.connected
    outcome = _outcome(result, no_client)
    summary = {
        "tissue": entry.name,
        "source": entry.source,
        "outcome": outcome,
        "architecture": setup.architecture,
        "renderer": setup.renderer if setup.architecture == "model" else None,
        "slave": slave,
        "grid_nodes": nodes if slave == "psm" else None,
        "operator": args.operator or "model",
        "device_mode": setup.device.mode,
        "force_scale": setup.scaling.force_scale,
        "depth_scale": setup.scaling.depth_scale,
        "channel": {
            "delay_s": setup.channel.delay,
            "jitter_s": setup.channel.jitter,
            "loss": setup.channel.loss,
            "forward": _counts(loop.forward),
            "backward": _counts(loop.backward),
        },
        "samples": int(loop.trace.t.size),
        "assessment": result.as_dict(),
        "limits": {**setup.limits.as_dict(), "counts": dict(loop.guard.counts)},
        "device_saturated_ticks": loop.device.saturated,
        "warnings": warnings,
        "columns": {c.name: f"{c.doc} [{c.unit}]" for c in _columns()},
        "csv": str(outs.csv),
        "plot": None if outs.plot is None else str(outs.plot),
        "rerun": str(outs.rerun.path) if outs.rerun.path else outs.rerun.mode,
    }
    if bridge is not None:
        summary["bridge"] = {
            "address": list(bridge.address),
            "format": bridge.wire.name,
            "connected": bridge.connected,
            "counts": dict(bridge.counts),
            "rejected": bridge.rejected,
            "watchdog_halts_s": master.halts,
        }
    for line in warnings:
        common.warn(f"tissuesim teleop: warning: {line}")
    if args.json:
        print(dumps_json(summary))
    else:
        r = result
        delay_ms = setup.channel.delay * 1e3
        head = f"{entry.name} ({setup.architecture}, delay {delay_ms:g} ms, {slave})"
        files = f" -> {outs.csv}" + (f", {outs.plot}" if outs.plot else "")
        if no_client:
            host, port = bridge.address
            seconds, received = setup.steps * setup.dt, bridge.counts["received"]
            print(
                f"{head}: no client connected to udp://{host}:{port} in {seconds:g} s "
                f"({received} datagrams, none accepted); the arm stayed where it was{files}"
            )
            return 0
        passive = {True: "passive", False: "not passive", None: "passivity n/a"}[r.passive]
        print(
            f"{head}: {outcome}, {passive}; peak slave force {r.peak_force:.4g} N, force "
            f"error RMS {r.force_error_rms:.3g} N ({100 * r.force_error_relative:.3g} %)"
            f"{files}"
        )
    return 0


def _outcome(result, no_client: bool) -> str:
    """One phrase for what happened: no client, not judged, stable or UNSTABLE."""
    if no_client:
        return "no client connected"
    if result.stable is None:
        return "not judged (no hold in contact)"
    return "stable" if result.stable else "UNSTABLE"


def _counts(channel) -> dict:
    return {
        "sent": channel.sent,
        "lost": channel.lost,
        "delivered": channel.delivered,
        "stale": channel.stale,
    }


def _columns():
    from tissuesim.teleop.loop import TRACE

    return TRACE


def _run_study(args) -> int:
    from tissuesim.teleop.study import StudyConfig, run_phase

    participants = _opt(args, "participants")
    if not 1 <= participants <= 100_000:
        raise ParameterError("participants", f"must be 1..100000, got {participants}")
    _check_scales(args)
    scales = (20.0, 30.0, 40.0, 50.0) if args.depth_scale is None else (args.depth_scale,)
    config = StudyConfig(
        depth_scales=scales,
        force_scale=args.force_scale,
        delay=_quantity(args, "delay", "time"),
        hold=_quantity(args, "hold", "time", strict=True),
        participants=participants,
        seed=args.seed,
        slave="scene" if args.slave == "psm" else "lumped",
    )
    from tissuesim.teleop.channel import MAX_DELAY

    if config.delay > MAX_DELAY:
        raise ParameterError(
            "delay", f"--delay must be at most {MAX_DELAY:g} s, got {config.delay:g} s"
        )
    plot = None
    if args.plot is not None:
        plot = common.outputs(args).plot  # checked like any output
    phases = ("phase1", "phase2") if args.study == "both" else (args.study,)
    results = [run_phase(name, config) for name in phases]
    if plot is not None:
        from tissuesim.io import Transaction

        with Transaction() as tx:
            _plot_study(tx.reserve(plot), results)
    if args.json:
        print(dumps_json([r.summary() for r in results]))
    else:
        for r in results:
            s = r.reference_shares()
            shares = ", ".join(f"{k} {100 * v:.1f} %" for k, v in s.items() if v > 0)
            thesis = ", ".join(f"{k} {100 * v:.0f} %" for k, v in r.phase.thesis.items())
            print(
                f"{r.phase.name}: real {r.phase.reference} matched to its own model in "
                f"{100 * r.match_rate:.1f} % ({shares}); thesis: {thesis}"
            )
    return 0


def _plot(path, trace, setup, name) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from tissuesim.io import atomic_path

    s, t = trace.series, trace.t
    fs, ds = setup.scaling.force_scale, setup.scaling.depth_scale
    fig, (top, mid, bottom) = plt.subplots(
        3, 1, figsize=(9, 8), sharex=True, constrained_layout=True
    )
    top.plot(t, 1e3 * s["slave_target_m"], "k--", lw=0.8, label=f"master travel / {ds:g} (target)")
    top.plot(t, 1e3 * s["slave_depth_m"], label="slave depth")
    top.set_ylabel("depth [mm]")
    mid.plot(t, s["master_force_N"] / fs, label=f"master force / {fs:g}")
    mid.plot(t, s["slave_force_N"], lw=0.8, label="slave F/T force")
    mid.set_ylabel("force [N] (slave scale)")
    bottom.plot(t, 1e3 * trace.network_energy, label="network energy")
    bottom.axhline(0.0, color="k", lw=0.5)
    bottom.set_ylabel("energy [mJ]")
    bottom.set_xlabel("time [s]")
    for ax in (top, mid, bottom):
        ax.grid(True, alpha=0.3)
        ax.legend(loc="upper right")
    fig.suptitle(f"{name}: {setup.architecture}, delay {setup.channel.delay * 1e3:g} ms")
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=120, format="png")
    plt.close(fig)


def _plot_study(path, results) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(
        1, len(results), figsize=(5 * len(results), 4.5), constrained_layout=True, squeeze=False
    )
    for ax, r in zip(axes[0], results, strict=True):
        im = ax.imshow(r.shares, vmin=0, vmax=1, cmap="viridis")
        ticks = np.arange(len(r.labels))
        ax.set_xticks(ticks, r.labels)
        ax.set_yticks(ticks, r.labels)
        ax.set_xlabel("model chosen")
        ax.set_ylabel("real sample")
        ax.set_title(f"{r.phase.name}: x{r.config.force_scale or r.phase.force_scale:g} force")
        for i in ticks:
            for j in ticks:
                ax.text(
                    j,
                    i,
                    f"{100 * r.shares[i, j]:.0f}",
                    ha="center",
                    va="center",
                    color="w" if r.shares[i, j] < 0.5 else "k",
                    fontsize=8,
                )
        fig.colorbar(im, ax=ax, shrink=0.8)
    fig.savefig(path, dpi=120, format="png")
    plt.close(fig)
