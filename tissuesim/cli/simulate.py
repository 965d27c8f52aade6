"""``tissuesim simulate``: reaction force of one element under a protocol."""

import time

from tissuesim import library, rerun_log
from tissuesim.cli import output_options, protocol_options
from tissuesim.errors import OptionError, ParameterError
from tissuesim.jobs.protocol import check_samples
from tissuesim.jobs.validity import check_range, range_violations
from tissuesim.outputs import dumps_json, write_csv
from tissuesim.rheology import model_class
from tissuesim.simulate import Response, simulate
from tissuesim.units import parameter_dimension, parse_quantity

DEFAULT_TISSUE = "beef-liver-nonlinear"  # Table 4.4, nonlinear set


def add_parser(sub) -> None:
    p = sub.add_parser(
        "simulate",
        help="force of a tissue model under an indentation protocol (CSV, plot, JSON)",
        description="Simulate the reaction force of one lumped element. Quantities carry units "
        "(4mm, 100mm/min, 60s, 1ms, 400mm2); output files are SI, and --protocol file reads "
        "an SI CSV or a testing-machine export. A library tissue runs only within the range "
        "it was measured over (see 'tissuesim tissues') unless --force.",
    )
    src = p.add_argument_group("tissue")
    src.add_argument(
        "--tissue", help=f"library entry (default {DEFAULT_TISSUE}; see 'tissuesim tissues')"
    )
    src.add_argument(
        "--model", help="model name instead of a tissue, with every --param (default: none)"
    )
    src.add_argument(
        "--param",
        action="append",
        metavar="NAME=VALUE",
        help="parameter with unit, e.g. k1=57.8N/m, b1=9987Ns/m, kappa1=1522/m, delta=1.8mm, "
        "A=0.05N, tau1=2s, g1=0.3 (fractions and exponents bare): "
        "with --model, every parameter; with an explicit --tissue, a lumped value (after "
        "--area) that overrides the entry's (default: none)",
    )
    src.add_argument(
        "--area",
        help="surface for specific sets or to rescale a lumped set, e.g. 400mm2 (default: the "
        "entry's own)",
    )
    src.add_argument(
        "--force",
        action="store_true",
        help="run a tissue marked unusable, or outside its measured range (a warning says so; "
        "default off)",
    )
    protocol_options.add_protocol_args(p, "60s", ("step", "ramp", "ramp-hold", "cycle", "file"))
    output_options.add_output_args(p, "simulate", csv="time_s,depth_m,force_N", plot="default")
    p.set_defaults(run=run)


def _params(args):
    """(model params, provenance dict, library entry or None) from the tissue options."""
    if args.model and args.tissue:
        raise OptionError("give either --tissue or --model, not both")
    if args.param and not (args.model or args.tissue):
        raise OptionError("--param needs --model (every parameter) or --tissue (overrides one)")
    overrides = {}
    for item in args.param or []:
        name, sep, value = item.partition("=")
        name = name.strip()
        if not sep or not name:
            raise ParameterError(item, "write --param NAME=VALUE, e.g. k1=57.8N/m")
        overrides[name] = parse_quantity(value, parameter_dimension(name), f"--param {name}")
    area = parse_quantity(args.area, "area", "--area") if args.area else None
    if area is not None and not area > 0:
        raise ParameterError("area", f"must be > 0, got {args.area}")
    if args.model:
        if area is not None:
            raise OptionError("--area applies to library tissues; --model takes lumped values")
        if args.force:
            raise OptionError("--force applies to library tissues, not to --model")
        cls = model_class(args.model)
        params = cls.from_dict(overrides)
        return params, {"tissue": None, "model": cls.name, "source": "command line"}, None
    entry = library.get(args.tissue or DEFAULT_TISSUE, force=args.force)
    params = entry.model_params(area)
    info = {"tissue": entry.name, "model": entry.model, "source": entry.source, "kind": entry.kind}
    if overrides:
        params = params.replace(**overrides)
        info["source"] += f", with {', '.join(overrides)} set on the command line"
        info["overridden_params"] = sorted(overrides)
    if entry.ambiguities:
        info["ambiguities"] = list(entry.ambiguities)
    if area is not None or entry.kind == "specific":
        info["area_m2"] = area if area is not None else entry.area_m2
    return params, info, entry


def run(args) -> int:
    params, info, entry = _params(args)
    proto = protocol_options.protocol(args)
    outs = output_options.outputs(args, inputs=(proto.file,))
    thickness = entry.validity.thickness_m if entry and entry.validity else None
    if proto.kind == "file":
        history = proto.history()
        depth = float(history.x.max())
        warning = check_range("simulate", entry, proto, depth, args.force, thickness)
    else:
        depth = proto.depth
        warning = check_range("simulate", entry, proto, depth, args.force, thickness)
        dt = protocol_options.sample_period(args)
        check_samples(proto.duration, dt, proto.corners, "shorten it or raise --dt")
        history = proto.history(dt)

    with outs.session() as tx:
        output_options.warn(warning)
        start = time.perf_counter()
        if params.uses_network:
            response = simulate(params, history)
        else:  # QLV: its own compiled step, not the network's
            response = Response(history.t, history.x, params.simulate(history.t, history.x))
        wall = time.perf_counter() - start
        label = info["tissue"] or info["model"]
        cols = {"time_s": response.t, "depth_m": response.x, "force_N": response.force}
        write_csv(tx.reserve(outs.csv), cols)
        meta = {**info, "params (SI)": params.as_dict(), "protocol": history.description}
        with rerun_log.Recorder(outs.rerun, "simulate", meta, tx) as log:
            log.scalars(
                response.t, {"forces/reaction": response.force, "depth/indenter": response.x}
            )
            log.curve_2d("force_vs_depth", response.x * 1e3, response.force)
        if outs.plot is not None:
            from tissuesim.plotting import plot_force_curves

            title = f"{label}: {history.description.get('protocol', '')}"
            plot_force_curves(
                tx.reserve(outs.plot), response.t, response.x, {label: response.force}, title=title
            )
    summary = {
        **info,
        "params": params.as_dict(),
        "protocol": history.description,
        "measured_range": entry.validity.as_dict() if entry and entry.validity else None,
        "outside_measured_range": range_violations(entry, proto, depth),
        "samples": int(response.t.size),
        "duration_s": history.duration,
        "peak_force_N": response.peak_force,
        "final_force_N": response.final_force,
        "csv": str(outs.csv),
        "plot": None if outs.plot is None else str(outs.plot),
        "rerun": str(outs.rerun.path) if outs.rerun.path else outs.rerun.mode,
        "wall_time_s": wall,
    }
    if args.json:
        print(dumps_json(summary))
    else:
        tail = f" -> {outs.csv}" + (f", {outs.plot}" if outs.plot else "")
        tail += f", {outs.rerun.path}" if outs.rerun.path else ""
        print(
            f"{label}: peak {response.peak_force:.4g} N, final {response.final_force:.4g} N "
            f"over {history.duration:.4g} s{tail}"
        )
    return 0
