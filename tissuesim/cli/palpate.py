"""``tissuesim palpate``: the PSM presses an indenter into the distributed tissue (the main job).

The options are parsed here (units converted to SI); the rules are the job's
(:class:`tissuesim.jobs.palpate.PalpationJob`). :func:`prepare` (build and check) and
:func:`execute` (run and write) are the command without its printing: a sweep's
palpation runs them too (:mod:`tissuesim.sweep.cli_task`).
"""

import atexit
import gc
import os
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING

from tissuesim import rerun_log
from tissuesim.arm import CHOICES as ARM_CHOICES
from tissuesim.cli import output_options, protocol_options
from tissuesim.errors import OptionError
from tissuesim.indenters import KINDS, Indenter
from tissuesim.jobs.tissue import DEFAULT_TISSUE
from tissuesim.outputs import dumps_json, write_csv, writer_process
from tissuesim.tissue import CONTACT_MODES, DEFAULT_CONTACT
from tissuesim.tissue.grid import COUPLINGS, TISSUE_POISSON
from tissuesim.units import parse_quantity

if TYPE_CHECKING:
    from tissuesim.jobs.palpate import PalpationJob

DEFAULT_GRID = 32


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
        "--arm",
        default="psm",
        choices=ARM_CHOICES,
        help="arm driving the indenter, or mocap: a kinematic indenter (default psm)",
    )
    p.add_argument("--indenter", default="flat", choices=KINDS, help="indenter (default flat)")
    p.add_argument(
        "--indenter-size",
        help="flat: face side (default 30mm); wedge: edge length (30mm); sphere: radius (5mm)",
    )
    p.add_argument("--tissue", help=f"library entry (default {DEFAULT_TISSUE})")
    p.add_argument(
        "--tissue-map",
        metavar="FILE",
        help="heterogeneous tissue: a TOML map or a shipped example's name (docs/tissue-maps.md; "
        "default: none, the uniform --tissue)",
    )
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
        "--edges",
        choices=("free", "fixed"),
        help="the membrane's patch edges: free (a cut specimen, the default) or fixed (a "
        "patch of a larger organ: the surface beyond stays put)",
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
    protocol_options.add_protocol_args(p, "10s", ("ramp", "ramp-hold", "cycle", "file"), dt=False)
    out = output_options.add_output_args(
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


def _point(text: str) -> tuple[float, float]:
    """``X,Y`` (lengths with units) [m]."""
    parts = text.split(",")
    if len(parts) != 2:
        raise OptionError(f"--at takes X,Y (e.g. 2mm,-1mm), got {text!r}")
    x, y = (parse_quantity(v.strip(), "length", "--at") for v in parts)
    return x, y


def tissue(args):
    """The :class:`~tissuesim.jobs.tissue.Tissue` of ``--tissue`` or ``--tissue-map``."""
    from tissuesim.jobs.tissue import Tissue

    if args.tissue_map:
        if args.tissue:
            raise OptionError("give either --tissue or --tissue-map (its base), not both")
        return Tissue.from_map(args.tissue_map, args.force)
    return Tissue.from_entry(args.tissue or DEFAULT_TISSUE, args.force)


def job(args, frames_every: int = 0):
    """The :class:`~tissuesim.jobs.palpate.PalpationJob` the options describe (SI)."""
    from tissuesim.jobs.palpate import PalpationJob

    what = tissue(args)
    cell = parse_quantity(args.cell, "length", "--cell") if args.cell else None
    lateral = parse_quantity(args.lateral, "stiffness", "--lateral") if args.lateral else 0.0
    thickness = None
    if args.thickness:
        thickness = parse_quantity(args.thickness, "length", "--thickness")
    at = _point(args.at) if args.at else (0.0, 0.0)
    ind = Indenter.default(args.indenter)
    if args.indenter_size:
        ind = Indenter(
            args.indenter, parse_quantity(args.indenter_size, "length", "--indenter-size")
        )
    return PalpationJob(
        what,
        protocol_options.protocol(args),
        arm=args.arm,
        indenter=ind,
        nodes=args.grid,
        cell=cell,
        coupling=args.coupling,
        lateral=lateral,
        edges=args.edges or "free",
        thickness=thickness,
        poisson=args.poisson,
        contact=args.contact,
        at=at,
        frames_every=frames_every,
    )


@dataclass(frozen=True)
class Prepared:
    """A palpation ready to run: the checked job, its checked outputs and the warnings
    of its run (what :func:`prepare` refused did not get here)."""

    job: "PalpationJob"
    outputs: output_options.Outputs
    warnings: list[str]
    force: bool


def prepare(args) -> Prepared:
    """The job the options describe, checked with its outputs before any work:
    every refusal is raised here (one :class:`~tissuesim.errors.TissueSimError`)."""
    built = job(args)
    outs = output_options.outputs(args, inputs=built.inputs)
    recording = outs.rerun.mode != "off"
    if args.rerun_every is not None and not recording:
        raise OptionError("--rerun-every has no effect with --rerun off")
    if args.rerun_every is not None and args.rerun_every < 1:
        raise OptionError(f"--rerun-every must be >= 1, got {args.rerun_every}")
    every = args.rerun_every or max(1, round(1.0 / (built.timestep * rerun_log.FRAMES_PER_SECOND)))
    built = replace(built, frames_every=every if recording else 0)
    return Prepared(built, outs, built.check(args.force), args.force)


def execute(
    prepared: Prepared, progress=None, warn=output_options.warn, processes: bool = False
) -> dict:
    """Run a palpation from :func:`prepare` inside its output transaction and write its
    outputs (CSV, plot, recording); its summary (what ``--json`` prints). ``warn``
    takes each warning line (default: stderr); ``progress`` as
    :meth:`tissuesim.session.Session.run`. ``processes``: the plot and a saved recording
    are written by a child process (:class:`~tissuesim.outputs.WriterProcess`) that
    imports matplotlib and rerun while the simulation runs, and writes them while this
    one writes the CSV (for one command; a process that runs many jobs imports them
    once, and writes here)."""
    from tissuesim import plotting

    built, outs = prepared.job, prepared.outputs
    written = {
        "tissuesim.plotting": outs.plot is not None,
        "tissuesim.rerun_log": outs.rerun.mode == "save",
    }
    modules = [m for m, used in written.items() if used]
    with outs.session() as tx, writer_process(*modules, enabled=processes) as writer:
        for line in prepared.warnings:
            warn(line)
        meta = built.metadata()
        with rerun_log.Recorder(outs.rerun, "palpate", meta, tx, writer) as log:
            result = built.run(progress, output_options.streamer(log), force=prepared.force)
            rec = result.recording
            for line in result.warnings:
                warn(f"warning: {line}")
            csv = tx.reserve(outs.csv)
            if outs.plot is not None:
                g, ind = built.grid, built.indenter
                plotting.draw(
                    writer,
                    plotting.plot_force_curves,
                    tx.reserve(outs.plot),
                    rec.t,
                    rec["depth_m"],
                    {
                        "tissue reaction": rec["force_N"],
                        "contact": rec["contact_force_N"],
                        "arm F/T": rec["arm_force_N"],
                    },
                    title=f"{built.tissue.name}: {built.arm}, {ind.kind}, {g.nx}x{g.ny} nodes",
                )
            log.palpation(rec)
            log.force_depth(rec)
            log.blueprint()
            write_csv(csv, rec.table())  # while the writer, if any, draws and records
    return result.summary(
        {
            "csv": str(outs.csv),
            "rerun": str(outs.rerun.path) if outs.rerun.path else outs.rerun.mode,
            "plot": None if outs.plot is None else str(outs.plot),
        }
    )


def run(args) -> int:
    # palpate renders nothing through MuJoCo: without this, importing mujoco sets up its
    # OpenGL context, whose glfw starts a Python subprocess to read its version (0.2 s)
    os.environ.setdefault("MUJOCO_GL", "disable")
    from tissuesim import session

    prepared = prepare(args)
    summary = execute(prepared, session.terminal_progress("palpate"), processes=True)
    if args.json:
        print(dumps_json(summary))
    else:
        outs, name = prepared.outputs, prepared.job.tissue.name
        tail = f" -> {outs.csv}" + (f", {outs.plot}" if outs.plot else "")
        tail += f", {outs.rerun.path}" if outs.rerun.path else ""
        rtf = summary["real_time_factor"]
        print(
            f"{name} ({args.arm}, {args.indenter}, {args.grid}x{args.grid}): peak "
            f"{summary['peak_force_N']:.4g} N, final {summary['final_force_N']:.4g} N"
            + (f", {rtf:.2g}x real time" if rtf else "")
            + tail
        )
    # the run is over: at exit, the interpreter's collections would walk every object the
    # imports made (numba, matplotlib, rerun...) again and again (0.5 to 1 s of CPU here);
    # frozen, they are freed as they are released (every output is closed by now)
    atexit.unregister(gc.freeze)  # once, however often main() runs in this process
    atexit.register(gc.freeze)
    return 0
