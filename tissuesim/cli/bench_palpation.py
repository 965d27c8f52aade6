"""``tissuesim bench-palpation``: palpation strategies on the benchmark's phantoms, one
Parquet row per (strategy, phantom, seed) run (docs/palpation-benchmark.md)."""

import dataclasses
import json
import sys
from pathlib import Path

from tissuesim.errors import OptionError


def add_parser(sub) -> None:
    from tissuesim.active.phantoms import SETS
    from tissuesim.active.strategies import STRATEGIES

    p = sub.add_parser(
        "bench-palpation",
        help="score palpation strategies (raster, random, Gaussian-process active search) on "
        "the shipped phantoms (Parquet table)",
        description="Run every strategy on every phantom of a set with seeds 0..N-1: fast "
        "presses (a 3 mm sphere 3 mm deep, the kinematic indenter, the thesis's force "
        "sensor) until the strategy stops, a Gaussian-process map of the presses and the "
        "outlines of the inclusions it finds fitted through the press's forward model, scored "
        "against the phantom's truth: presses, simulated time, travel, localisation and "
        "area error, IoU, symmetric difference, sensitivity, specificity, false inclusions. "
        "One row per run in FILE.parquet (the sweep table's layout).",
    )
    p.add_argument(
        "--strategy",
        action="append",
        metavar="S",
        help=f"a strategy, repeatable: {', '.join(STRATEGIES)} (default: all of them)",
    )
    p.add_argument(
        "--phantoms",
        default="all",
        metavar="SET",
        help=f"a set ({', '.join(SETS)}) or comma-separated phantom names (default all)",
    )
    p.add_argument(
        "--seeds",
        type=int,
        default=3,
        metavar="N",
        help="seeds 0..N-1 per strategy and phantom (default 3)",
    )
    p.add_argument(
        "--coupling",
        default="columns",
        metavar="C",
        help="the tissue's mechanics: columns (the thesis's independent surface elements) or "
        "layer (a layer of its material; an 8 mm sphere 0.4 mm deep on 64 x 64 nodes, "
        "within the strain the liver was measured to) (default columns)",
    )
    p.add_argument(
        "--budget",
        type=int,
        metavar="N",
        help="most presses per run (default: each strategy's own: raster 81, others 30)",
    )
    p.add_argument(
        "--engine",
        choices=("local", "ray"),
        default="local",
        help="local: this machine's processes (--workers); ray: a Ray cluster, through the "
        "sweep engine (default local)",
    )
    p.add_argument(
        "--workers",
        type=int,
        metavar="N",
        help="runs at once, >= 1 (default 1 with --engine local: in this process, one run "
        "after another; Ray: the cluster's CPUs)",
    )
    p.add_argument(
        "--address",
        help="Ray cluster address (--engine ray; default: start a local Ray instance)",
    )
    p.add_argument(
        "--out", required=True, metavar="FILE.parquet", help="the table to write (required)"
    )
    p.add_argument(
        "--json",
        action="store_true",
        help="print the rows as JSON instead of a table (default off)",
    )
    p.set_defaults(run=run)


def run(args) -> int:
    from tissuesim.active import PressSetup, run_bench
    from tissuesim.active.phantoms import phantoms
    from tissuesim.active.press import COUPLINGS
    from tissuesim.active.strategies import STRATEGIES
    from tissuesim.outputs import check_output, dumps_json
    from tissuesim.sweep import table

    names = args.strategy or list(STRATEGIES)
    unknown = [s for s in names if s not in STRATEGIES]
    if unknown:
        raise OptionError(f"--strategy: unknown {unknown[0]!r} (known: {', '.join(STRATEGIES)})")
    if args.seeds < 1:
        raise OptionError(f"--seeds must be >= 1, got {args.seeds}")
    if args.workers is not None and args.workers < 1:
        raise OptionError(f"--workers must be >= 1, got {args.workers}")
    if args.budget is not None and args.budget < 2:
        raise OptionError(f"--budget must be >= 2 presses, got {args.budget}")
    if args.coupling not in COUPLINGS:
        raise OptionError(f"--coupling: unknown {args.coupling!r} (known: {', '.join(COUPLINGS)})")
    setup = PressSetup.benchmark(args.coupling)
    chosen = phantoms(args.phantoms)
    out = check_output(Path(args.out), (".parquet",))

    def progress(row) -> None:
        print(
            f"{row['task_id']}: {row.get('out.presses')} presses, {row['wall_time_s']:.1f} s",
            file=sys.stderr,
        )

    eng = engine(args)
    if eng is None:
        rows = run_bench(names, chosen, args.seeds, setup, args.budget, progress)
    else:
        from tissuesim.sweep.palpation import run_bench_on

        rows = run_bench_on(eng, names, chosen, args.seeds, setup, args.budget, progress)
    rows = [with_input(r, "in.coupling", args.coupling) for r in rows]
    meta = {
        "command": "bench-palpation",
        "strategies": names,
        "phantoms": args.phantoms,
        "seeds": args.seeds,
        "budget": args.budget,
        "coupling": args.coupling,
        "engine": args.engine,
        "workers": args.workers,
        "press": dataclasses.asdict(setup),
    }
    table.write(out, rows, meta)
    if args.json:
        print(dumps_json(rows))
    else:
        print(json.dumps({"runs": len(rows), "out": str(out)}))
    return 0


def with_input(row: dict, key: str, value) -> dict:
    """``row`` with the input ``key`` after its last input (``in.*``)."""
    items = list(row.items())
    at = 1 + max(i for i, (k, _) in enumerate(items) if k.startswith("in."))
    return dict([*items[:at], (key, value), *items[at:]])


def engine(args):
    """The sweep engine of ``--engine`` and ``--workers``, or None: one local worker runs in
    this process (no worker process to start)."""
    if args.engine == "local" and (args.workers or 1) == 1:
        return None
    from tissuesim.cli.sweep import make_engine

    return make_engine(args)
