"""``tissuesim bench-palpation``: palpation strategies on the benchmark's phantoms, one
Parquet row per (strategy, phantom, seed) run (docs/palpation-benchmark.md)."""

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
        "--budget",
        type=int,
        metavar="N",
        help="most presses per run (default: each strategy's own: raster 81, others 30)",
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
    from tissuesim.active import run_bench
    from tissuesim.active.phantoms import phantoms
    from tissuesim.active.strategies import STRATEGIES
    from tissuesim.outputs import check_output, dumps_json
    from tissuesim.sweep import table

    names = args.strategy or list(STRATEGIES)
    unknown = [s for s in names if s not in STRATEGIES]
    if unknown:
        raise OptionError(f"--strategy: unknown {unknown[0]!r} (known: {', '.join(STRATEGIES)})")
    if args.seeds < 1:
        raise OptionError(f"--seeds must be >= 1, got {args.seeds}")
    if args.budget is not None and args.budget < 2:
        raise OptionError(f"--budget must be >= 2 presses, got {args.budget}")
    chosen = phantoms(args.phantoms)
    out = check_output(Path(args.out), (".parquet",))

    def progress(row) -> None:
        print(
            f"{row['task_id']}: {row.get('out.presses')} presses, {row['wall_time_s']:.1f} s",
            file=sys.stderr,
        )

    rows = run_bench(names, chosen, args.seeds, budget=args.budget, progress=progress)
    meta = {
        "command": "bench-palpation",
        "strategies": names,
        "phantoms": args.phantoms,
        "seeds": args.seeds,
        "budget": args.budget,
    }
    table.write(out, rows, meta)
    if args.json:
        print(dumps_json(rows))
    else:
        print(json.dumps({"runs": len(rows), "out": str(out)}))
    return 0
