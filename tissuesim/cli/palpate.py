"""``tissuesim palpate``: the PSM presses an indenter into the distributed tissue (the main job)."""

import json

import numpy as np

from tissuesim import library, rerun_log
from tissuesim.arm import CHOICES as ARM_CHOICES
from tissuesim.cli import common
from tissuesim.errors import OptionError, ParameterError, ProtocolError, ValidityError
from tissuesim.indenters import KINDS, Indenter
from tissuesim.io import write_csv
from tissuesim.tissue import CONTACT_MODES, DEFAULT_CONTACT, PATCH_SIDE
from tissuesim.tissue.grid import COUPLINGS, SPECIMEN_HEIGHT, TISSUE_POISSON
from tissuesim.units import parse_quantity

DEFAULT_TISSUE = "beef-liver-nonlinear-specific"  # Table 4.6 (Table 4.4 nonlinear / 4e-4 m^2)
DEFAULT_GRID = 32
MAX_SURFACE_VALUES = 30_000_000
"""Largest number of node depths [frames x nodes] a recording keeps (240 MB in memory,
about 1 GB of recording)."""


def add_parser(sub) -> None:
    p = sub.add_parser(
        "palpate",
        help="palpate the distributed tissue in MuJoCo with the PSM (CSV, plot, JSON)",
        description="A MuJoCo palpation: an arm (or a kinematic indenter) presses an indenter "
        "into a grid of distributed tissue elements. Defaults: the PSM, a 30 mm flat punch, the "
        "Table 4.6 liver set on a 20 x 20 mm patch of 32 x 32 nodes, 100 mm/min to 4 mm held "
        "10 s. The protocol is sampled at the physics step (1 ms). The tissue runs only within "
        "the range it was measured over (see 'tissuesim tissues') unless --force, and never "
        "deeper than its thickness (20 mm).",
    )
    p.add_argument(
        "--arm", default="psm", choices=ARM_CHOICES,
        help="arm driving the indenter, or mocap: a kinematic indenter (default psm)",
    )  # fmt: skip
    p.add_argument("--indenter", default="flat", choices=KINDS, help="indenter (default flat)")
    p.add_argument(
        "--indenter-size",
        help="flat: face side (default 30mm); wedge: edge length (30mm); sphere: radius (5mm)",
    )
    p.add_argument("--tissue", help=f"library entry (default {DEFAULT_TISSUE})")
    p.add_argument(
        "--tissue-map", metavar="FILE",
        help="heterogeneous tissue: a TOML map or a shipped example's name (docs/tissue-maps.md; "
        "default: none, the uniform --tissue)",
    )  # fmt: skip
    p.add_argument(
        "--force",
        action="store_true",
        help="run a tissue marked unusable, or outside its measured range (a warning says so; "
        "default off)",
    )
    p.add_argument(
        "--contact",
        default=DEFAULT_CONTACT,
        choices=list(CONTACT_MODES),
        help=f"how the tissue meets the indenter (default {DEFAULT_CONTACT}: the tissue solves "
        "its own contact; mujoco: nodes touched by MuJoCo's contact, the second code path)",
    )
    p.add_argument(
        "--grid",
        type=int,
        default=DEFAULT_GRID,
        help=f"nodes per side, 1..256 (default {DEFAULT_GRID})",
    )
    p.add_argument("--cell", help="node spacing (default: 20 mm / grid)")
    p.add_argument(
        "--coupling",
        choices=COUPLINGS,
        help="how the surface nodes act on each other: columns (independent, as in the "
        "thesis), membrane (a surface tension, --lateral) or layer (the surface of a layer of "
        "the tissue's material on a rigid base, docs/layer.md); default columns, or membrane "
        "with --lateral",
    )
    p.add_argument(
        "--lateral",
        help="the membrane's surface tension (default: none; given alone it means "
        "--coupling membrane)",
    )
    p.add_argument(
        "--thickness",
        help="tissue thickness on its rigid base (default 20mm, the thesis's specimens)",
    )
    p.add_argument(
        "--poisson",
        type=float,
        help=f"the layer's Poisson's ratio, 0..0.5 (default {TISSUE_POISSON:g}: incompressible)",
    )
    p.add_argument(
        "--at",
        metavar="X,Y",
        help="the surface point pressed, from the patch centre (default 0,0; e.g. 2mm,-1mm)",
    )
    common.add_protocol_args(p, "10s", ("ramp", "ramp-hold", "cycle", "file"), dt=False)
    out = common.add_output_args(
        p,
        "palpate",
        csv="time_s,depth_m,force_N, contact and arm forces, commanded depth, tip, deepest node",
        plot="default",
        rerun="save",
    )
    out.add_argument(
        "--rerun-every",
        type=int,
        help="log the surface every K physics steps, K >= 1 (default: 30 frames per simulated "
        "second)",
    )
    p.set_defaults(run=run)


def specific_tissue(name: str, force: bool):
    """Specific (per m^2) parameters of a library entry, or a clear error."""
    entry = library.get(name, force=force)
    if entry.kind != "specific" and entry.area_m2 is None:
        raise ParameterError(
            "tissue", f"{name!r} has no reference area, so no specific values for a grid"
        )
    return entry, entry.specific_params()


def _entry(name: str, force: bool, seen: list):
    """:func:`specific_tissue`, keeping every entry a map names (their ranges apply)."""
    entry, specific = specific_tissue(name, force)
    if entry not in seen:
        seen.append(entry)
    return entry, specific


def _coupling(args) -> tuple[str, float]:
    """The coupling and the membrane's tension [N/m] the options ask for."""
    lateral = parse_quantity(args.lateral, "stiffness", "--lateral") if args.lateral else 0.0
    coupling = args.coupling or ("membrane" if lateral > 0 else "columns")
    if coupling == "membrane" and not lateral > 0:
        raise OptionError("--coupling membrane needs --lateral, a tension > 0 (e.g. 20N/m)")
    if coupling != "membrane" and lateral > 0:
        raise OptionError(f"--lateral is the membrane's tension: it has no effect on {coupling}")
    if args.poisson is not None and coupling != "layer":
        raise OptionError(f"--poisson is the layer's: it has no effect on {coupling}")
    if args.poisson is not None and not 0.0 <= args.poisson <= 0.5:
        raise ParameterError("poisson", f"must be in [0, 0.5], got {args.poisson}")
    return coupling, lateral


def _point(text: str) -> tuple[float, float]:
    """``X,Y`` (lengths with units) [m]."""
    parts = text.split(",")
    if len(parts) != 2:
        raise OptionError(f"--at takes X,Y (e.g. 2mm,-1mm), got {text!r}")
    x, y = (parse_quantity(v.strip(), "length", "--at") for v in parts)
    return x, y


def _describe(grid) -> str:
    if grid.coupling == "membrane":
        return f"membrane {grid.lateral:g} N/m"
    if grid.coupling == "layer":
        return f"layer {grid.thickness * 1e3:g} mm, Poisson {grid.poisson:g}"
    return "columns"


def _strain_notes(rec, entry) -> list[str]:
    """The layer's local strain against the strain its tissue was measured to."""
    v = entry.validity
    if "max_strain" not in rec or v is None or not v.thickness_m:
        return []
    measured, reached = v.depth_m / v.thickness_m, float(rec["max_strain"].max())
    if reached <= measured * (1 + 1e-9):
        return []
    return [f"the layer's local strain reached {reached:.3g}, beyond the {measured:.3g} "
            f"{entry.name} was measured to: its law is extrapolated there"]  # fmt: skip


def run(args) -> int:
    from tissuesim import palpation, scene, session
    from tissuesim.tissue import GridSpec

    tissue_map, entries = None, []
    if args.tissue_map:
        from tissuesim.tissue import maps

        if args.tissue:
            raise OptionError("give either --tissue or --tissue-map (its base), not both")
        tissue_map = maps.load(args.tissue_map, lambda n: _entry(n, args.force, entries)[1])
        entry, specific = entries[0], tissue_map.base
    else:
        entry, specific = specific_tissue(args.tissue or DEFAULT_TISSUE, args.force)
        entries = [entry]
    if not 1 <= args.grid <= 256:
        raise ParameterError("grid", f"must be 1..256 nodes a side, got {args.grid}")
    cell = parse_quantity(args.cell, "length", "--cell") if args.cell else PATCH_SIDE / args.grid
    coupling, lateral = _coupling(args)
    # the node law is the specimen's: its height turns depth into strain
    height = (entry.validity.thickness_m if entry.validity else None) or SPECIMEN_HEIGHT
    thickness = height
    if args.thickness:
        thickness = parse_quantity(args.thickness, "length", "--thickness")
        if not thickness > 0:
            raise ParameterError("thickness", f"must be > 0, got {args.thickness}")
        if coupling != "layer" and abs(thickness - height) > 1e-9 * height:
            raise OptionError(
                f"--thickness {args.thickness}: {coupling} carry the law of the "
                f"{height * 1e3:g} mm specimen {entry.name} was measured on; another "
                "thickness needs --coupling layer"
            )
    at = _point(args.at) if args.at else (0.0, 0.0)
    ind = Indenter.default(args.indenter)
    if args.indenter_size:
        ind = Indenter(
            args.indenter, parse_quantity(args.indenter_size, "length", "--indenter-size")
        )
    grid = GridSpec(args.grid, args.grid, cell, thickness=thickness, lateral=lateral,
                    coupling=coupling, specimen_height=height,
                    poisson=TISSUE_POISSON if args.poisson is None else args.poisson)  # fmt: skip
    half = grid.size[0] / 2
    if max(abs(at[0]), abs(at[1])) > half:
        raise ParameterError("at", f"{args.at} is off the {2 * half * 1e3:g} mm patch")
    spec = scene.SceneSpec(arm=args.arm, indenter=ind, grid=grid, contact=args.contact)
    dt = scene.world_timestep()  # the protocol runs at the physics step
    proto = common.protocol(args)
    map_files = (tissue_map.source, *tissue_map.files()) if tissue_map else ()
    outs = common.outputs(args, inputs=(proto.file, *map_files))
    recording = outs.rerun.mode != "off"
    if args.rerun_every is not None and not recording:
        raise OptionError("--rerun-every has no effect with --rerun off")
    if args.rerun_every is not None and args.rerun_every < 1:
        raise OptionError(f"--rerun-every must be >= 1, got {args.rerun_every}")
    every = args.rerun_every or max(1, round(1.0 / (dt * rerun_log.FRAMES_PER_SECOND)))

    if proto.kind == "file":
        history = proto.history()
        if history.x[0] != 0.0:
            raise ProtocolError("a palpation starts at the surface: the first depth must be 0")
        depth = float(history.x.max())
    else:
        depth = proto.depth
    warnings = [common.check_range("palpate", e, proto, depth, args.force, grid.thickness)
                for e in entries]  # the base's range and every region tissue's  # fmt: skip
    duration = history.duration if proto.kind == "file" else proto.duration
    common.check_samples(duration, dt, proto.corners, "shorten the protocol")
    frames = duration / dt / every + 1
    if recording and frames * grid.n > MAX_SURFACE_VALUES:
        raise ValidityError(
            f"the recording would keep {frames:.3g} surface frames of {grid.n} nodes, more than "
            f"{MAX_SURFACE_VALUES:.3g} values: raise --rerun-every or use --rerun off"
        )
    if proto.kind != "file":
        history = proto.history(dt)

    tissue = tissue_map.network(grid) if tissue_map else specific
    job = palpation.Palpation(spec, tissue, history, frames_every=every if recording else 0,
                              at=at)  # fmt: skip
    meta = {
        "tissue": entry.name,
        "source": entry.source,
        "params (specific, SI)": specific.as_dict(),
        "protocol": history.description,
        "arm": args.arm,
        "indenter": f"{ind.kind} {ind.size * 1e3:g} mm",
        "grid": f"{grid.nx} x {grid.ny} nodes, cell {cell * 1e3:g} mm, {_describe(grid)}",
        "contact": args.contact,
    }
    if tissue_map:
        meta["tissue map"] = tissue_map.describe()
    with outs.session() as tx:
        for line in warnings:
            common.warn(line)
        with rerun_log.Recorder(outs.rerun, "palpate", meta, tx) as log:
            live = common.streamer(log)

            rec = palpation.palpate(job, session.terminal_progress("palpate"), stream=live)
            notes = rec.notes + _strain_notes(rec, entry)
            for line in notes:
                common.warn(f"warning: {line}")
            log.palpation(rec)
            log.force_depth(rec)
            log.blueprint()
        write_csv(tx.reserve(outs.csv), rec.table())
        if outs.plot is not None:
            from tissuesim.plotting import plot_force_curves

            plot_force_curves(
                tx.reserve(outs.plot),
                rec.t,
                rec["depth_m"],
                {
                    "tissue reaction": rec["force_N"],
                    "contact": rec["contact_force_N"],
                    "arm F/T": rec["arm_force_N"],
                },  # fmt: skip
                title=f"{entry.name}: {args.arm}, {args.indenter}, {args.grid}x{args.grid} nodes",
            )
    force = rec["force_N"]
    peak = int(force.argmax())
    steps = rec.step_seconds
    summary = {
        "tissue": entry.name,
        "source": entry.source,
        "specific_params": specific.as_dict(),
        "tissue_map": tissue_map.describe() if tissue_map else None,
        "measured_range": entry.validity.as_dict() if entry.validity else None,
        "outside_measured_range": common.range_violations(entry, proto, depth),
        "arm": args.arm,
        "contact": args.contact,
        "indenter": {"kind": ind.kind, "size_m": ind.size},
        "grid": {
            "nodes": [grid.nx, grid.ny],
            "cell_m": cell,
            "patch_m": list(grid.size),
            "coupling": grid.coupling,
            "lateral_N_per_m": lateral,
            "thickness_m": grid.thickness,
            "poisson": grid.poisson if grid.coupling == "layer" else None,
            "specimen_height_m": grid.specimen_height if grid.coupling == "layer" else None,
        },
        "at_m": list(at),
        "warnings": notes,
        "protocol": history.description,
        "samples": int(rec.t.size),
        "peak_force_N": float(force[peak]),
        "peak_depth_m": float(rec["depth_m"].max()),
        "final_force_N": float(force[-1]),
        "final_contact_force_N": float(rec["contact_force_N"][-1]),
        "final_arm_force_N": float(rec["arm_force_N"][-1]),
        "columns": {c.name: f"{c.doc} [{c.unit}]" for c in rec.columns},
        "csv": str(outs.csv),
        "rerun": str(outs.rerun.path) if outs.rerun.path else outs.rerun.mode,
        "plot": None if outs.plot is None else str(outs.plot),
        "wall_time_s": rec.wall_time_s,
        "us_per_step": {
            "median": 1e6 * float(np.median(steps)),
            "p99": 1e6 * float(np.percentile(steps, 99)),
        },  # fmt: skip
        "real_time_factor": rec.real_time_factor,
    }
    if args.json:
        print(json.dumps(summary, indent=2))
    else:
        tail = f" -> {outs.csv}" + (f", {outs.plot}" if outs.plot else "")
        tail += f", {outs.rerun.path}" if outs.rerun.path else ""
        rtf = summary["real_time_factor"]
        print(
            f"{entry.name} ({args.arm}, {args.indenter}, {grid.nx}x{grid.ny}): peak "
            f"{summary['peak_force_N']:.4g} N, final {summary['final_force_N']:.4g} N"
            + (f", {rtf:.2g}x real time" if rtf else "")
            + tail
        )
    return 0
