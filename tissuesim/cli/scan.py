"""``tissuesim scan``: palpate the patch point by point (or sliding, or where a palpation
strategy chooses), map its stiffness, find the inclusion.

The options are parsed here (units converted to SI); the rules are the job's
(:class:`tissuesim.jobs.scan.ScanningJob`). :func:`prepare` (build and check) and
:func:`execute` (run and write) are the command without its printing: a sweep runs
them too (:mod:`tissuesim.sweep.cli_task`).
"""

from dataclasses import dataclass
from pathlib import Path

from tissuesim import detection, rerun_log
from tissuesim.cli import output_options
from tissuesim.cli.palpate import DEFAULT_GRID
from tissuesim.errors import OptionError, OutputError
from tissuesim.indenters import KINDS, Indenter
from tissuesim.jobs.scan import DEFAULT_STRATEGY, MODES, SENSORS, ScanningJob
from tissuesim.jobs.tissue import DEFAULT_TISSUE
from tissuesim.outputs import check_output, dumps_json, is_stream, write_csv
from tissuesim.units import parse_quantity

DEFAULTS = {
    "points": "9",
    "spacing": "1.5mm",
    "depth": "3mm",
    "rate": "750mm/min",
    "hold": "0.2s",
    "speed": "5mm/s",
    "sphere": "3mm",
    "flat": "2mm",
    "wedge": "30mm",
}
"""The default scan: the one docs/inclusions.md and tests/test_detection.py measure."""

DEFAULT_POINTS_TEXT = "9 (9 x 9)"


def add_parser(sub) -> None:
    p = sub.add_parser(
        "scan",
        help="scan the tissue for stiff inclusions: a raster of indentations, a sliding scan or "
        "an active search (stiffness map CSV, heat map, detection, JSON)",
        description="A scanning palpation in MuJoCo: a raster of ramp-hold indentations (depth "
        "or force target) or a sliding scan (constant depth, or constant force with the thesis's "
        "chapter 5 controller), a stiffness map (mean force / mean depth per point) and the "
        "inclusion it shows (centre, area, contrast, confidence; with --tissue-map, the errors "
        "against the map). Default: the PSM presses a 3 mm sphere 3 mm deep at 750 mm/min, held "
        "0.2 s, at 9 x 9 points 1.5 mm apart on the Table 4.6 liver (20 x 20 mm, 32 x 32 nodes), "
        "with the thesis's force sensor (2.5 mN resolution). docs/inclusions.md. --mode active: "
        "a palpation strategy presses (the kinematic indenter, each press on rested tissue) "
        "where it chooses within +-6 mm of the centre until it stops or its budget, the "
        "inclusions are fitted through the press's forward model and pressed at 3 and 2 mm "
        "for their depth (one CSV row per press); docs/palpation-benchmark.md.",
    )
    p.add_argument(
        "--arm",
        choices=["psm", "mocap"],
        help="the PSM or a kinematic indenter (default psm; --mode active: mocap, its only one)",
    )
    p.add_argument("--indenter", default="sphere", choices=KINDS, help="probe (default sphere)")
    p.add_argument(
        "--indenter-size",
        help="sphere: radius (default 3mm); flat: face side (default 2mm); wedge: "
        "edge length (default 30mm)",
    )
    tis = p.add_argument_group("tissue")
    tis.add_argument("--tissue", help=f"uniform library tissue (default {DEFAULT_TISSUE})")
    tis.add_argument(
        "--tissue-map",
        metavar="FILE",
        help="TOML tissue map, or a shipped example's name (liver-metastasis, "
        "liver-lesions; docs/tissue-maps.md); default: none (uniform)",
    )
    tis.add_argument(
        "--force",
        action="store_true",
        help="run a tissue marked unusable, or outside its measured range "
        "(a warning says so; default off)",
    )
    tis.add_argument(
        "--grid",
        type=int,
        default=DEFAULT_GRID,
        help=f"nodes per side, 1..256 (default {DEFAULT_GRID})",
    )
    tis.add_argument("--cell", help="node spacing (default: 20 mm / grid)")
    sc = p.add_argument_group("scan")
    sc.add_argument(
        "--mode",
        default="raster",
        choices=MODES,
        help="raster of indentations, sliding scan, or active: presses where a palpation "
        "strategy chooses (default raster)",
    )
    sc.add_argument("--points", help=f"N or COLSxROWS points (default {DEFAULT_POINTS_TEXT})")
    sc.add_argument("--spacing", help=f"between points (default {DEFAULTS['spacing']})")
    sc.add_argument("--depth", help=f"target depth (default {DEFAULTS['depth']})")
    sc.add_argument(
        "--target-force", help="target force instead of a depth, e.g. 4mN (default: none)"
    )
    sc.add_argument(
        "--max-depth",
        help="a force target's deepest press (default: the tissue's "
        "measured depth, within a sphere's radius)",
    )
    sc.add_argument("--rate", help=f"pressing rate (default {DEFAULTS['rate']})")
    sc.add_argument(
        "--hold", help=f"held at the target (sliding: before sliding) (default {DEFAULTS['hold']})"
    )
    sc.add_argument("--speed", help=f"sliding speed (default {DEFAULTS['speed']})")
    sc.add_argument(
        "--noise",
        default="thesis",
        choices=SENSORS,
        help="force sensor: thesis (2.5 mN resolution, noise of one step, 40 N) or "
        "off (ideal) (default thesis)",
    )
    sc.add_argument(
        "--seed",
        type=int,
        default=0,
        help="seed of the sensor noise (--mode active: and of the strategy's and the map's "
        "generators) (default 0)",
    )
    sc.add_argument(
        "--fit",
        metavar="MODEL",
        help="also fit MODEL to every point's press (local parameters; slow: one fit "
        "per point) (default: none)",
    )
    sc.add_argument(
        "--threshold",
        type=float,
        default=detection.THRESHOLD,
        help=f"detection significance (default {detection.THRESHOLD:g})",
    )
    from tissuesim.active.strategies import STRATEGIES

    sc.add_argument(
        "--strategy",
        choices=list(STRATEGIES),
        help=f"--mode active: the palpation strategy (default {DEFAULT_STRATEGY}: Gaussian-"
        "process level-set search; docs/palpation-benchmark.md)",
    )
    sc.add_argument(
        "--budget",
        type=int,
        help="--mode active: most presses of the map, >= 1 (default: the strategy's own: "
        "raster 81, others 30); the depth presses come on top: 2 per inclusion found",
    )
    out = output_options.add_output_args(
        p,
        "scan",
        csv="the stiffness map (x_m,y_m,depth_m,force_N,stiffness_N_per_m,...)",
        plot="default",
    )
    out.add_argument(
        "--trace", metavar="FILE.csv", help="CSV of the scan's every physics step (default: none)"
    )
    p.set_defaults(run=run)


def _points(text: str | None) -> tuple[int, int]:
    text = text or DEFAULTS["points"]
    parts = text.lower().split("x")
    try:
        values = [int(v) for v in parts]
    except ValueError:
        raise OptionError(f"--points: expected N or COLSxROWS, got {text!r}") from None
    if len(values) not in (1, 2) or not all(1 <= v <= 100 for v in values):
        raise OptionError(f"--points: expected N or COLSxROWS with 1..100 each, got {text!r}")
    return (values[0], values[-1])


def _quantity(args, name: str, dimension: str, default: str | None = None) -> float | None:
    text = getattr(args, name.replace("-", "_"))
    if text is None:
        if default is None:
            return None
        text = default
    value = parse_quantity(text, dimension, f"--{name}")
    if not value > 0:
        raise OptionError(f"--{name} must be > 0, got {text!r}")
    return value


def tissue(args):
    """The :class:`~tissuesim.jobs.tissue.Tissue` of ``--tissue`` or ``--tissue-map``."""
    from tissuesim.jobs.tissue import Tissue

    if args.tissue_map and args.tissue:
        raise OptionError("give either --tissue or --tissue-map (its base), not both")
    if args.tissue_map:
        return Tissue.from_map(args.tissue_map, args.force)
    return Tissue.from_entry(args.tissue or DEFAULT_TISSUE, args.force)


def job(args, what, frames_every: int = 0):
    """The :class:`~tissuesim.jobs.scan.ScanningJob` the options describe (SI) on the
    tissue ``what``."""
    cell = parse_quantity(args.cell, "length", "--cell") if args.cell else None
    size = _quantity(args, "indenter-size", "length", DEFAULTS[args.indenter])
    cols, rows = _points(args.points)
    hold = parse_quantity(args.hold or DEFAULTS["hold"], "time", "--hold")
    return ScanningJob(
        what,
        args.mode,
        args.arm,
        Indenter(args.indenter, size),
        args.grid,
        cell,
        cols,
        rows,
        spacing=_quantity(args, "spacing", "length", DEFAULTS["spacing"]),
        depth=_quantity(args, "depth", "length"),
        force=_quantity(args, "target-force", "force"),
        max_depth=_quantity(args, "max-depth", "length"),
        rate=_quantity(args, "rate", "rate", DEFAULTS["rate"]),
        hold=hold,
        speed=_quantity(args, "speed", "rate"),
        sensor=args.noise,
        seed=args.seed,
        fit=args.fit,
        threshold=args.threshold,
        frames_every=frames_every,
        strategy=args.strategy,
        budget=args.budget,
    )


@dataclass(frozen=True)
class Prepared:
    """A scan ready to run: the checked job, its checked outputs (``trace``: the
    ``--trace`` CSV, None without it) and the warnings of its run."""

    job: ScanningJob
    outputs: output_options.Outputs
    trace: Path | None
    warnings: list[str]
    force: bool


def prepare(args) -> Prepared:
    """The job the options describe, checked with its outputs before any work:
    every refusal is raised here (one :class:`~tissuesim.errors.TissueSimError`)."""
    from tissuesim import scene

    what = tissue(args)
    outs = output_options.outputs(args, inputs=what.files)
    if args.mode == "active" and args.trace is not None:
        raise OptionError(
            "--trace: an active scan's presses run in sessions of their own, so there is no "
            "trace of one (its CSV has a row per press)"
        )
    trace = _trace_output(args, outs, what.files)
    every = max(1, round(1.0 / (scene.world_timestep() * rerun_log.FRAMES_PER_SECOND)))
    built = job(args, what, every if outs.rerun.mode != "off" else 0)
    return Prepared(built, outs, trace, built.check(args.force), args.force)


def execute(prepared: Prepared, progress=None, warn=output_options.warn) -> dict:
    """Run a scan from :func:`prepare` inside its output transaction and write its
    outputs (map CSV, trace, plot, recording); its summary (what ``--json`` prints).
    ``warn`` takes each warning line (default: stderr); ``progress`` as
    :meth:`tissuesim.session.Session.run`."""
    built, outs, trace = prepared.job, prepared.outputs, prepared.trace
    if built.mode == "active":
        return _execute_active(prepared, warn)
    with outs.session() as tx:
        for line in prepared.warnings:
            warn(line)
        with rerun_log.Recorder(outs.rerun, "scan", built.metadata(), tx) as log:
            result = built.run(progress, output_options.streamer(log), force=prepared.force)
            log.palpation(result.recording)
            log.stiffness_map(result.map, result.detection)
            log.blueprint()
        write_csv(tx.reserve(outs.csv), result.table())
        if trace is not None:
            write_csv(tx.reserve(trace), result.recording.table())
        if outs.plot is not None:
            from tissuesim.plotting import plot_stiffness_map

            plot_stiffness_map(
                tx.reserve(outs.plot),
                result.map,
                result.detection,
                built.tissue.map,
                built.grid.size,
                title=f"{_name(built)}: {built.describe()}, {built.arm}",
            )
    return result.summary(
        {
            "csv": str(outs.csv),
            "trace": None if trace is None else str(trace),
            "plot": None if outs.plot is None else str(outs.plot),
            "rerun": str(outs.rerun.path) if outs.rerun.path else outs.rerun.mode,
        }
    )


def _execute_active(prepared: Prepared, warn) -> dict:
    """:func:`execute` for ``--mode active``: no recording (the job refuses one), the CSV
    of its presses and their plot."""
    built, outs = prepared.job, prepared.outputs
    with outs.session() as tx:
        for line in prepared.warnings:
            warn(line)
        result = built.run(force=prepared.force)
        table = result.table()
        write_csv(tx.reserve(outs.csv), table)
        summary = result.summary(
            {
                "csv": str(outs.csv),
                "plot": None if outs.plot is None else str(outs.plot),
                "rerun": outs.rerun.mode,
            }
        )
        if outs.plot is not None:
            from tissuesim.plotting import plot_active_scan

            m = built.tissue.map
            plot_active_scan(
                tx.reserve(outs.plot),
                table,
                summary["inclusions"],
                m,
                built.grid.size,
                built.press_setup.half_width,
                title=f"{_name(built)}: {built.describe()}",
            )
    return summary


def _name(job: ScanningJob) -> str:
    """What a plot's title calls the tissue: the map file's stem, or the tissue's name."""
    m = job.tissue.map
    return Path(m.source).stem if m and m.source else job.tissue.name


def run(args) -> int:
    from tissuesim import session

    prepared = prepare(args)
    summary = execute(prepared, session.terminal_progress("scan"))
    if args.json:
        print(dumps_json(summary))
    else:
        print(_line(prepared, summary))
    return 0


def _trace_output(args, outs, inputs) -> Path | None:
    """``--trace``, checked like the other outputs (writable, not another output or input)."""
    if args.trace is None:
        return None
    if args.trace == "":
        raise OutputError("--trace: the file name must not be empty")
    path = check_output(Path(args.trace))
    if is_stream(path):
        return path
    import os

    others = [("--out", outs.csv), ("--plot", outs.plot), ("--rerun", outs.rerun.path)]
    for option, other in others:
        if (
            other is not None
            and not is_stream(other)
            and os.path.realpath(other) == os.path.realpath(path)
        ):
            raise OutputError(f"--trace and {option} both name {args.trace}")
    for source in inputs:
        if source and os.path.realpath(source) == os.path.realpath(path):
            raise OutputError(f"--trace {args.trace} is also an input: it would be overwritten")
    return path


def _line(prepared: Prepared, summary: dict) -> str:
    """The text line of a scan, from its summary (what ``--json`` prints)."""
    outs, trace = prepared.outputs, prepared.trace
    what = f"{prepared.job.describe()}, {prepared.job.arm}"
    tail = f" -> {outs.csv}" + (f", {outs.plot}" if outs.plot else "")
    tail += f", {trace}" if trace else ""
    tail += f", {outs.rerun.path}" if outs.rerun.path else ""
    if prepared.job.mode == "active":
        return _active_line(what, summary) + tail
    det = summary["detection"]
    if not det["found"]:
        return f"scan ({what}): no inclusion (peak z {det['z_peak']:.3g})" + tail
    cx, cy = (1e3 * v for v in det["centre_m"])
    a = det["area_m2"]  # None: not finite
    area = f", area {a * 1e6:.3g} mm^2" if a is not None else ""
    head = (
        f"scan ({what}): inclusion at ({cx:.3g}, {cy:.3g}) mm{area}, "
        f"confidence {det['confidence']:.3g}"
    )
    truth = summary["ground_truth"]
    if truth and truth.get("localisation_error_m") is not None:
        head += f"; {1e3 * truth['localisation_error_m']:.2g} mm from the map's"
    return head + tail


def _active_line(what: str, summary: dict) -> str:
    """An active scan's text line: its presses and every inclusion it fitted."""
    presses = f"{summary['presses']} presses + {summary['depth_presses']} at depth"
    found = []
    for inc in summary["inclusions"]:
        cx, cy = (1e3 * v for v in inc["centre_m"])
        a, b = (1e3 * v for v in inc["semi_axes_m"])
        d, sd = inc["depth_m"], inc["depth_sd_m"]
        depth = f", {1e3 * d:.2g} +- {1e3 * sd:.2g} mm deep" if d is not None else ""
        found.append(f"inclusion at ({cx:.3g}, {cy:.3g}) mm, semi-axes {a:.3g} x {b:.3g} mm{depth}")
    return f"scan ({what}): {presses}; " + ("; ".join(found) or "no inclusion")
