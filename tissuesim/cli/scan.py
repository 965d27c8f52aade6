"""``tissuesim scan``: palpate the patch point by point (or sliding), map its stiffness, find
the inclusion."""

import json
import math
import time
from pathlib import Path

import numpy as np

from tissuesim import detection, library, rerun_log
from tissuesim.cli import common
from tissuesim.cli.palpate import DEFAULT_GRID, DEFAULT_TISSUE, specific_tissue
from tissuesim.errors import OptionError, OutputError, ParameterError, ValidityError
from tissuesim.indenters import KINDS, Indenter
from tissuesim.io import check_output, is_stream, write_csv
from tissuesim.tissue import PATCH_SIDE
from tissuesim.units import parse_quantity

MODES = ("raster", "sliding")
SENSORS = ("thesis", "off")
DEFAULTS = {"points": "9", "spacing": "1.5mm", "depth": "3mm", "rate": "750mm/min",
            "hold": "0.2s", "speed": "5mm/s",
            "sphere": "3mm", "flat": "2mm", "wedge": "30mm"}  # fmt: skip
"""The default scan: the one docs/inclusions.md and tests/test_detection.py measure."""

DEFAULT_POINTS_TEXT = "9 (9 x 9)"

MAX_SURFACE_VALUES = 30_000_000
"""Largest number of node depths [frames x nodes] a recording keeps (as ``palpate``)."""


def add_parser(sub) -> None:
    p = sub.add_parser(
        "scan",
        help="scan the tissue for stiff inclusions: a raster of indentations or a sliding scan "
        "(stiffness map CSV, heat map, detection, JSON)",
        description="A scanning palpation in MuJoCo: a raster of ramp-hold indentations (depth "
        "or force target) or a sliding scan (constant depth, or constant force with the thesis's "
        "chapter 5 controller), a stiffness map (mean force / mean depth per point) and the "
        "inclusion it shows (centre, area, contrast, confidence; with --tissue-map, the errors "
        "against the map). Default: the PSM presses a 3 mm sphere 3 mm deep at 750 mm/min, held "
        "0.2 s, at 9 x 9 points 1.5 mm apart on the Table 4.6 liver (20 x 20 mm, 32 x 32 nodes), "
        "with the thesis's force sensor (2.5 mN resolution). docs/inclusions.md.",
    )
    p.add_argument("--arm", default="psm", choices=["psm", "mocap"],
                   help="the PSM or a kinematic indenter (default psm)")  # fmt: skip
    p.add_argument("--indenter", default="sphere", choices=KINDS,
                   help="probe (default sphere)")  # fmt: skip
    p.add_argument("--indenter-size",
                   help="sphere: radius (default 3mm); flat: face side (default 2mm); wedge: "
                   "edge length (default 30mm)")  # fmt: skip
    tis = p.add_argument_group("tissue")
    tis.add_argument("--tissue", help=f"uniform library tissue (default {DEFAULT_TISSUE})")
    tis.add_argument("--tissue-map", metavar="FILE",
                     help="TOML tissue map, or a shipped example's name (liver-metastasis, "
                     "liver-lesions; docs/tissue-maps.md); default: none (uniform)")  # fmt: skip
    tis.add_argument("--force", action="store_true",
                     help="run a tissue marked unusable, or outside its measured range "
                     "(a warning says so; default off)")  # fmt: skip
    tis.add_argument("--grid", type=int, default=DEFAULT_GRID,
                     help=f"nodes per side, 1..256 (default {DEFAULT_GRID})")  # fmt: skip
    tis.add_argument("--cell", help="node spacing (default: 20 mm / grid)")
    sc = p.add_argument_group("scan")
    sc.add_argument("--mode", default="raster", choices=MODES,
                    help="raster of indentations or sliding scan (default raster)")  # fmt: skip
    sc.add_argument("--points", help=f"N or COLSxROWS points (default {DEFAULT_POINTS_TEXT})")
    sc.add_argument("--spacing", help=f"between points (default {DEFAULTS['spacing']})")
    sc.add_argument("--depth", help=f"target depth (default {DEFAULTS['depth']})")
    sc.add_argument("--target-force", help="target force instead of a depth, e.g. 4mN "
                    "(default: none)")  # fmt: skip
    sc.add_argument("--max-depth", help="a force target's deepest press (default: the tissue's "
                    "measured depth, within a sphere's radius)")  # fmt: skip
    sc.add_argument("--rate", help=f"pressing rate (default {DEFAULTS['rate']})")
    sc.add_argument("--hold", help="held at the target (sliding: before sliding) (default "
                    f"{DEFAULTS['hold']})")  # fmt: skip
    sc.add_argument("--speed", help=f"sliding speed (default {DEFAULTS['speed']})")
    sc.add_argument("--noise", default="thesis", choices=SENSORS,
                    help="force sensor: thesis (2.5 mN resolution, noise of one step, 40 N) or "
                    "off (ideal) (default thesis)")  # fmt: skip
    sc.add_argument("--seed", type=int, default=0, help="seed of the sensor noise (default 0)")
    sc.add_argument("--fit", metavar="MODEL",
                    help="also fit MODEL to every point's press (local parameters; slow: one fit "
                    "per point) (default: none)")  # fmt: skip
    sc.add_argument("--threshold", type=float, default=detection.THRESHOLD,
                    help=f"detection significance (default {detection.THRESHOLD:g})")  # fmt: skip
    out = common.add_output_args(
        p, "scan", csv="the stiffness map (x_m,y_m,depth_m,force_N,stiffness_N_per_m,...)",
        plot="default",
    )  # fmt: skip
    out.add_argument("--trace", metavar="FILE.csv",
                     help="CSV of the scan's every physics step (default: none)")  # fmt: skip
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


def _tissue(args):
    """(what the session takes, the map or None, the entries whose ranges apply)."""
    from tissuesim.tissue import maps

    if args.tissue_map and args.tissue:
        raise OptionError("give either --tissue or --tissue-map (its base), not both")
    if not args.tissue_map:
        entry, specific = specific_tissue(args.tissue or DEFAULT_TISSUE, args.force)
        return specific, None, [entry]
    names = []

    def resolve(name):
        names.append(name)
        return specific_tissue(name, args.force)[1]

    tissue_map = maps.load(args.tissue_map, resolve)
    return tissue_map, tissue_map, [library.get(n, force=True) for n in dict.fromkeys(names)]


def run(args) -> int:
    from tissuesim import scene, session
    from tissuesim.scan import IDEAL_SENSOR, THESIS_SENSOR
    from tissuesim.scan.raster import RasterRun, RasterScan
    from tissuesim.scan.sliding import SlidingRun, SlidingScan
    from tissuesim.tissue import GridSpec

    tissue, tissue_map, entries = _tissue(args)
    if not 1 <= args.grid <= 256:
        raise ParameterError("grid", f"must be 1..256 nodes a side, got {args.grid}")
    cell = parse_quantity(args.cell, "length", "--cell") if args.cell else PATCH_SIDE / args.grid
    grid = GridSpec(args.grid, args.grid, cell)
    size = _quantity(args, "indenter-size", "length", DEFAULTS[args.indenter])
    ind = Indenter(args.indenter, size)
    cols, rows = _points(args.points)
    spacing = _quantity(args, "spacing", "length", DEFAULTS["spacing"])
    force = _quantity(args, "target-force", "force")
    if force is not None and args.depth is not None:
        raise OptionError("give either --depth or --target-force, not both")
    depth = None if force is not None else _quantity(args, "depth", "length", DEFAULTS["depth"])
    if args.max_depth is not None and force is None:
        raise OptionError("--max-depth applies to a --target-force scan only")
    measured = min((e.validity.depth_m for e in entries if e.validity), default=4e-3)
    max_depth = _quantity(args, "max-depth", "length") or (
        min(measured, ind.size) if ind.kind == "sphere" else measured
    )
    rate = _quantity(args, "rate", "rate", DEFAULTS["rate"])
    if args.mode == "raster" and args.speed is not None:
        raise OptionError("--speed applies to a sliding scan only")
    hold = parse_quantity(args.hold or DEFAULTS["hold"], "time", "--hold")
    if not hold >= 0:
        raise OptionError(f"--hold must be >= 0, got {args.hold!r}")
    spec = scene.SceneSpec(arm=args.arm, indenter=ind, grid=grid)
    sensor = THESIS_SENSOR if args.noise == "thesis" else IDEAL_SENSOR
    if args.fit is not None:
        from tissuesim.rheology import model_class

        model_class(args.fit)  # an unknown model fails now, not after the scan
    common_kw = dict(scene=spec, tissue=tissue, cols=cols, rows=rows, spacing=spacing,
                     depth=depth, force=force, rate=rate, hold=hold, max_depth=max_depth,
                     sensor=sensor, seed=args.seed)  # fmt: skip
    if args.mode == "raster":
        job = RasterScan(**common_kw)
    else:
        job = SlidingScan(speed=_quantity(args, "speed", "rate", DEFAULTS["speed"]), **common_kw)

    deepest = depth if depth is not None else max_depth
    proto = common.Protocol("ramp-hold", deepest, rate, hold if args.mode == "raster" else None)
    warnings = [common.check_range("scan", e, proto, deepest, args.force, grid.thickness)
                for e in entries]  # fmt: skip
    inputs = (tissue_map.source, *tissue_map.files()) if tissue_map is not None else ()
    outs = common.outputs(args, inputs=inputs)
    trace = _trace_output(args, outs, inputs)
    recording = outs.rerun.mode != "off"

    prepared = RasterRun(job) if args.mode == "raster" else SlidingRun(job)
    dt = prepared.session.timestep
    common.check_samples(prepared.steps * dt, dt, 0, "use fewer points or a shorter hold")
    every = max(1, round(1.0 / (dt * rerun_log.FRAMES_PER_SECOND)))
    if recording and (prepared.steps / every + 1) * grid.n > MAX_SURFACE_VALUES:
        raise ValidityError(
            f"the recording would keep more than {MAX_SURFACE_VALUES:.3g} node depths: use "
            "--rerun off or a coarser grid"
        )
    what = f"{args.mode} {cols}x{rows}, {spacing * 1e3:g} mm"
    meta = {
        "scan": what, "arm": args.arm, "indenter": f"{ind.kind} {ind.size * 1e3:g} mm",
        "tissue": tissue_map.describe() if tissue_map else entries[0].name,
        "target": f"depth {depth * 1e3:g} mm" if depth else f"force {force * 1e3:g} mN",
        "sensor": args.noise, "grid": f"{grid.nx} x {grid.ny} nodes, cell {cell * 1e3:g} mm",
    }  # fmt: skip
    start = time.perf_counter()
    with outs.session() as tx:
        for line in warnings:
            common.warn(line)
        with rerun_log.Recorder(outs.rerun, "scan", meta, tx) as log:
            live = common.streamer(log)

            result = prepared.run(session.terminal_progress("scan"), stream=live,
                                  frames_every=every if recording else 0)  # fmt: skip
            log.palpation(result.recording)
            m = result.map
            if args.fit is not None:
                from dataclasses import replace

                m = replace(m, params=detection.local_parameters(result.curves, args.fit,
                                                                 args.seed))  # fmt: skip
            det = detection.detect(m, threshold=args.threshold)
            truth = detection.compare(det, m, tissue_map, grid) if tissue_map else None
            log.stiffness_map(m, det)
            log.blueprint()
        write_csv(tx.reserve(outs.csv), detection.map_table(m, det, tissue_map, grid))
        if trace is not None:
            write_csv(tx.reserve(trace), result.recording.table())
        if outs.plot is not None:
            from tissuesim.plotting import plot_stiffness_map

            name = Path(tissue_map.source).stem if tissue_map else entries[0].name
            plot_stiffness_map(tx.reserve(outs.plot), m, det, tissue_map, grid.size,
                               title=f"{name}: {what}, {args.arm}")  # fmt: skip
    summary = _summary(args, job, result, m, det, truth, entries, tissue_map, outs, trace,
                       time.perf_counter() - start)  # fmt: skip
    if args.json:
        print(json.dumps(summary, indent=2))
    else:
        print(_line(what, args, det, truth, outs, trace))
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
        if other is not None and not is_stream(other) and \
                os.path.realpath(other) == os.path.realpath(path):  # fmt: skip
            raise OutputError(f"--trace and {option} both name {args.trace}")
    for source in inputs:
        if source and os.path.realpath(source) == os.path.realpath(path):
            raise OutputError(f"--trace {args.trace} is also an input: it would be overwritten")
    return path


def _summary(args, job, result, m, det, truth, entries, tissue_map, outs, trace, wall) -> dict:
    rec = result.recording
    valid = np.isfinite(m.stiffness)
    return {
        "mode": args.mode,
        "arm": args.arm,
        "indenter": {"kind": job.scene.indenter.kind, "size_m": job.scene.indenter.size},
        "tissue": tissue_map.describe() if tissue_map else entries[0].name,
        "sources": {e.name: e.source for e in entries},
        "raster": {"cols": job.cols, "rows": job.rows, "spacing_m": job.spacing},
        "target": {
            "depth_m": job.depth,
            "force_N": job.force,
            "max_depth_m": job.max_depth,
            "rate_m_s": job.rate,
        },  # fmt: skip
        "sensor": {
            "model": args.noise,
            "resolution_N": job.sensor.resolution,
            "noise_N": job.sensor.noise,
            "seed": job.seed,
        },  # fmt: skip
        "map": {
            "points": int(m.n),
            "valid_points": int(valid.sum()),
            "median_stiffness_N_per_m": float(np.median(m.stiffness[valid])),
            "median_relative_se": float(np.median(m.noise[valid] / m.stiffness[valid])),
            "footprint_variance_m2": m.footprint_var,
            "local_parameters": sorted(m.params),
        },
        "detection": det.summary(),
        "ground_truth": truth,
        "force_target_hit_max_depth": int(np.sum(result.reached_max)),
        "samples": int(rec.t.size),
        "simulated_s": float(rec.t[-1]),
        "wall_time_s": wall,
        "real_time_factor": rec.real_time_factor,
        "csv": str(outs.csv),
        "trace": None if trace is None else str(trace),
        "plot": None if outs.plot is None else str(outs.plot),
        "rerun": str(outs.rerun.path) if outs.rerun.path else outs.rerun.mode,
    }


def _line(what, args, det, truth, outs, trace) -> str:
    tail = f" -> {outs.csv}" + (f", {outs.plot}" if outs.plot else "")
    tail += f", {trace}" if trace else ""
    tail += f", {outs.rerun.path}" if outs.rerun.path else ""
    if not det.found:
        head = f"scan ({what}, {args.arm}): no inclusion (peak z {det.z_peak:.3g})"
    else:
        cx, cy = (1e3 * v for v in det.centre)
        area = f", area {det.area * 1e6:.3g} mm^2" if math.isfinite(det.area) else ""
        head = (f"scan ({what}, {args.arm}): inclusion at ({cx:.3g}, {cy:.3g}) mm{area}, "
                f"confidence {det.confidence:.3g}")  # fmt: skip
        if truth and truth.get("localisation_error_m") is not None:
            head += f"; {1e3 * truth['localisation_error_m']:.2g} mm from the map's"
    return head + tail
