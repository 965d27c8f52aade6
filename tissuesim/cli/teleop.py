"""``tissuesim teleop``: teleoperated palpation with force feedback (thesis chapter 6).

The options are parsed here (units converted to SI); the rules are the jobs'
(:class:`tissuesim.jobs.teleop.TeleopJob`, :class:`~tissuesim.jobs.teleop.TeleopStudyJob`).
:func:`prepare` (build and check) and :func:`execute` (run and write) are the command
without its printing, as :mod:`tissuesim.cli.palpate`'s are (a sweep's runs).
"""

from dataclasses import dataclass, replace
from typing import TYPE_CHECKING

from tissuesim import library, rerun_log
from tissuesim.cli import output_options
from tissuesim.errors import OptionError
from tissuesim.jobs.teleop import DEFAULT_TISSUE, UDP_DURATION
from tissuesim.outputs import dumps_json, write_csv
from tissuesim.units import parse_quantity

if TYPE_CHECKING:
    from tissuesim.jobs.teleop import TeleopJob, TeleopStudyJob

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
        help="how force comes back (default direct)",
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
        help=f"length of the run (default: the operator's palpation; udp: {UDP_DURATION:g}s)",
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
    output_options.add_output_args(
        p,
        "teleop",
        csv="time_s, the session's read-outs (PSM) and the master and slave traces",
        plot="default",
        rerun="off",
    )
    p.set_defaults(run=run)


QUANTITIES = {
    "delay": "time",
    "jitter": "time",
    "hold": "time",
    "speed": "rate",
    "duration": "time",
    "watchdog": "time",
}
"""Options read as quantities, and their dimensions (``--target``'s is its intent's)."""

PLAIN = (
    "architecture",
    "loss",
    "force_scale",
    "depth_scale",
    "operator",
    "intent",
    "cycles",
    "mode",
    "slave",
    "renderer",
    "bind",
    "port",
)
"""Options passed to the job as they are parsed (None: the job's default)."""

STUDY_PLAIN = ("participants", "depth_scale", "force_scale", "slave")
"""The same, of ``--study``."""


def _given(args, names) -> list[str]:
    return [n for n in names if getattr(args, n, None) is not None]


def _quantities(args, dimensions: dict[str, str]) -> dict[str, float]:
    """The given quantity options, SI."""
    return {
        name: parse_quantity(getattr(args, name), dimension, "--" + name.replace("_", "-"))
        for name, dimension in dimensions.items()
        if getattr(args, name, None) is not None
    }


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


def job(args, entry, frames_every: int = 0) -> "TeleopJob":
    """The :class:`~tissuesim.jobs.teleop.TeleopJob` the options describe (SI)."""
    from tissuesim.jobs.teleop import TeleopJob

    given = {name: getattr(args, name) for name in _given(args, PLAIN)}
    given.update(_quantities(args, QUANTITIES))
    intent = args.intent or "depth"
    given.update(_quantities(args, {"target": "length" if intent == "depth" else "force"}))
    if args.grid is not None:
        given["nodes"] = args.grid
    if args.format is not None:
        given["wire"] = args.format
    return TeleopJob(entry, seed=args.seed, frames_every=frames_every, **given)


def study_job(args) -> "TeleopStudyJob":
    """The :class:`~tissuesim.jobs.teleop.TeleopStudyJob` of ``--study`` (SI)."""
    from tissuesim.jobs.teleop import TeleopStudyJob

    given = {name: getattr(args, name) for name in _given(args, STUDY_PLAIN)}
    given.update(_quantities(args, {"delay": "time", "hold": "time"}))
    return TeleopStudyJob(args.study, seed=args.seed, **given)


@dataclass(frozen=True)
class Prepared:
    """A teleoperation (or a study) ready to run: the checked job, its checked outputs
    (a study's: None without ``--plot``), the warnings of its run and, for
    ``--operator udp``, its bridge, bound (:func:`execute` closes it)."""

    job: "TeleopJob | TeleopStudyJob"
    outputs: output_options.Outputs | None
    warnings: list[str]
    force: bool
    bridge: object = None


def prepare(args) -> Prepared:
    """The job the options describe, checked with its outputs before any work (the
    bridge's address bound last): every refusal is raised here (one
    :class:`~tissuesim.errors.TissueSimError`)."""
    _check_options(args)
    entry = library.get(args.tissue, force=args.force)
    if args.study:
        built = study_job(args)
        outs = output_options.outputs(args) if args.plot is not None else None
        return Prepared(built, outs, built.check(args.force), args.force)
    built = job(args, entry)
    warnings = built.check(args.force)
    outs = output_options.outputs(args)
    if outs.rerun.mode != "off" and built.slave == "psm":  # surface frames for rerun
        every = max(1, round(1.0 / (built.dt * rerun_log.FRAMES_PER_SECOND)))
        built = replace(built, frames_every=every)
    bridge = built.open_bridge() if built.operator == "udp" else None
    return Prepared(built, outs, warnings, args.force, bridge)


def execute(prepared: Prepared, progress=None, warn=output_options.warn):
    """Run a teleoperation from :func:`prepare` inside its output transaction and write
    its outputs (CSV, plot, recording), or simulate a study (and plot it); what ``--json``
    prints (a study: one summary per phase). ``warn`` takes each stderr line (default:
    stderr); ``progress`` as :meth:`tissuesim.session.Session.run`."""
    return _summary(prepared, _execute(prepared, progress, warn))


def _execute(prepared: Prepared, progress, warn=output_options.warn):
    from tissuesim.jobs.teleop import TeleopStudyJob

    if isinstance(prepared.job, TeleopStudyJob):
        return _study(prepared)
    from tissuesim.plotting import plot_teleoperation
    from tissuesim.teleop.loop import TRACE

    built, outs, bridge = prepared.job, prepared.outputs, prepared.bridge
    try:
        with outs.session() as tx:
            for line in prepared.warnings:
                warn(line)
            if bridge is not None:
                host, port = bridge.address
                warn(
                    f"tissuesim teleop: listening on udp://{host}:{port} for {built.seconds:g} "
                    f"s, {bridge.wire.name} (packets: docs/teleop.md)"
                )
            with rerun_log.Recorder(outs.rerun, "teleop", built.metadata(), tx) as log:
                psm = built.slave == "psm"
                stream = output_options.streamer(log) if psm else None
                result = built.run(progress, stream, prepared.force, bridge)
                rec = result.recording
                if psm:
                    log.palpation(rec)
                else:
                    log.scalars(rec.t, {c.path: rec[c.name] for c in TRACE})
            write_csv(tx.reserve(outs.csv), result.table())
            if outs.plot is not None:
                s = result.setup
                plot_teleoperation(
                    tx.reserve(outs.plot),
                    result.loop.trace,
                    s.scaling.depth_scale,
                    s.scaling.force_scale,
                    f"{built.entry.name}: {s.architecture}, delay {s.channel.delay * 1e3:g} ms",
                )
    finally:
        if bridge is not None:
            bridge.close()
    for line in result.warnings:
        warn(f"tissuesim teleop: warning: {line}")
    return result


def _study(prepared: Prepared):
    result = prepared.job.run()
    if prepared.outputs is not None:
        from tissuesim.outputs import Transaction
        from tissuesim.plotting import plot_study

        with Transaction() as tx:
            plot_study(tx.reserve(prepared.outputs.plot), result.phases)
    return result


def _summary(prepared: Prepared, result):
    from tissuesim.jobs.teleop import TeleopStudyResult

    if isinstance(result, TeleopStudyResult):
        return result.summary()
    outs = prepared.outputs
    return result.summary(
        {
            "csv": str(outs.csv),
            "plot": None if outs.plot is None else str(outs.plot),
            "rerun": str(outs.rerun.path) if outs.rerun.path else outs.rerun.mode,
        }
    )


def run(args) -> int:
    from tissuesim.jobs.teleop import TeleopStudyResult
    from tissuesim.session import terminal_progress

    prepared = prepare(args)
    result = _execute(prepared, terminal_progress("teleop"))
    if args.json:
        print(dumps_json(_summary(prepared, result)))
    elif isinstance(result, TeleopStudyResult):
        for r in result.phases:
            s = r.reference_shares()
            shares = ", ".join(f"{k} {100 * v:.1f} %" for k, v in s.items() if v > 0)
            thesis = ", ".join(f"{k} {100 * v:.0f} %" for k, v in r.phase.thesis.items())
            print(
                f"{r.phase.name}: real {r.phase.reference} matched to its own model in "
                f"{100 * r.match_rate:.1f} % ({shares}); thesis: {thesis}"
            )
    else:
        _print(prepared, result)
    return 0


def _print(prepared: Prepared, result) -> None:
    """The run in one line."""
    built, outs, s = prepared.job, prepared.outputs, result.setup
    head = (
        f"{built.entry.name} ({s.architecture}, delay {s.channel.delay * 1e3:g} ms, {built.slave})"
    )
    files = f" -> {outs.csv}" + (f", {outs.plot}" if outs.plot else "")
    if result.no_client:
        host, port = result.bridge.address
        received = result.bridge.counts["received"]
        print(
            f"{head}: no client connected to udp://{host}:{port} in {built.seconds:g} s "
            f"({received} datagrams, none accepted); the arm stayed where it was{files}"
        )
        return
    r = result.assessment
    passive = {True: "passive", False: "not passive", None: "passivity n/a"}[r.passive]
    print(
        f"{head}: {result.outcome}, {passive}; peak slave force {r.peak_force:.4g} N, force "
        f"error RMS {r.force_error_rms:.3g} N ({100 * r.force_error_relative:.3g} %)"
        f"{files}"
    )
