"""``tissuesim sweep``: many independent runs (or fits of many specimens) from one spec."""

import json
import sys
from pathlib import Path

from tissuesim.cli import output_options
from tissuesim.errors import OptionError, OutputError

ENGINES = ("local", "ray")


def add_parser(sub) -> None:
    p = sub.add_parser(
        "sweep",
        help="run a grid or random sample of runs, or fit a population of specimens "
        "(local processes or Ray; Parquet table)",
        description="Run every task of a TOML spec (docs/sweeps.md): a tissuesim command over "
        "a grid, listed cases or seeded random draws of its options, or a population of "
        "measured specimens fitted alone and pooled. One row per run in DIR/table.parquet, "
        "each run's files in DIR/runs/<id>/. Finished runs are skipped when the sweep is "
        "run again; a failed run is a row with its error.",
    )
    p.add_argument("spec", metavar="SPEC.toml", help="sweep specification (required)")
    p.add_argument(
        "--out-dir",
        metavar="DIR",
        help="folder of the table and the runs "
        f"(default {output_options.DEFAULT_DIR}/sweep-<SPEC name>)",
    )
    p.add_argument(
        "--engine",
        choices=ENGINES,
        default="local",
        help="local: a pool of processes on this machine; ray: a Ray cluster (default local)",
    )
    p.add_argument(
        "--address",
        help="Ray cluster address, e.g. auto or ray://head:10001 (--engine ray; default: "
        "start a local Ray instance)",
    )
    p.add_argument(
        "--workers",
        type=int,
        help="runs at once, >= 1 (default: this machine's cores; Ray: the cluster's CPUs)",
    )
    p.add_argument(
        "--strict",
        action="store_true",
        help="exit 1 when a row of the table failed (default off: failures are rows, exit 0)",
    )
    p.add_argument(
        "--retry-failed",
        action="store_true",
        help="run failed rows again (default off: every finished row is kept)",
    )
    p.add_argument(
        "--dry-run",
        action="store_true",
        help="list the runs (and which are finished) and run nothing (default off)",
    )
    p.add_argument(
        "--report",
        action="store_true",
        help="draw the standard plots from the table into DIR/report/ and run nothing "
        "(default off)",
    )
    p.add_argument("--metric", help="summary output --report plots (default peak_force_N)")
    output_options.add_json_arg(p)
    p.set_defaults(run=run)


def _check_options(args) -> None:
    if args.workers is not None and args.workers < 1:
        raise OptionError(f"--workers must be >= 1, got {args.workers}")
    if args.address is not None and args.engine != "ray":
        raise OptionError("--address applies to --engine ray")
    if args.metric is not None and not args.report:
        raise OptionError("--metric applies to --report")
    if args.report and args.dry_run:
        raise OptionError("--report and --dry-run contradict each other")
    for flag, name in ((args.retry_failed, "--retry-failed"), (args.strict, "--strict")):
        if flag and (args.report or args.dry_run):
            raise OptionError(
                f"{name} has no effect with {'--report' if args.report else '--dry-run'}"
            )


def run(args) -> int:
    from tissuesim.sweep import SweepFolder, load

    _check_options(args)
    if args.out_dir == "":
        raise OutputError("--out-dir: the folder name must not be empty")
    spec = load(args.spec)
    stem = f"sweep-{Path(args.spec).stem}"
    root = Path(args.out_dir) if args.out_dir else output_options.DEFAULT_DIR / stem
    folder = SweepFolder(root)
    if args.report:
        return _report(args, spec, folder)
    folder.check(make_parent=args.out_dir is None)  # tissuesim-out/ is made when needed
    if args.dry_run:
        return _dry_run(args, spec, folder)
    engine = make_engine(args)
    from tissuesim.sweep import run_sweep

    metadata = {"spec": str(spec.path), "kind": spec.kind, "tasks": len(spec.tasks)}
    summary = run_sweep(
        list(spec.tasks), engine, folder, spec.text, metadata, retry_failed=args.retry_failed
    )
    population = None
    if spec.kind == "population":
        population = _population(summary.rows, folder)
    failed = summary.failed_rows
    report = {
        "spec": str(spec.path),
        "kind": spec.kind,
        "engine": engine.name,
        "workers": engine.workers,
        "tasks": summary.tasks,
        "skipped": summary.skipped,
        "ran": summary.ran,
        "ok": len(summary.rows) - len(failed),
        "failed": len(failed),
        "table": str(folder.table),
        "runs": str(folder.runs),
        "population": None if population is None else str(population),
        "failures": [{"task_id": r["task_id"], "error": r["error"]} for r in failed[:20]],
        "wall_time_s": summary.wall_time_s,
    }
    if args.json:
        print(json.dumps(report, indent=2))
    else:
        print(
            f"{spec.path}: {summary.tasks} runs, {summary.skipped} finished before, "
            f"{summary.ran} run now; {report['ok']} ok, {len(failed)} failed -> "
            f"{folder.table}"
        )
    if failed:
        what = f"{len(failed)} of {summary.tasks} runs failed (the error column of {folder.table})"
        if args.strict:
            print(f"tissuesim sweep: error: {what}", file=sys.stderr)
            return 1
        output_options.warn(f"tissuesim sweep: warning: {what}")
    return 0


def make_engine(args):
    """The engine ``--engine``, ``--address`` and ``--workers`` ask for (a missing Ray is
    an error here, before any work)."""
    if args.engine == "ray":
        from tissuesim.sweep.ray_engine import RayEngine, import_ray

        import_ray()  # a missing Ray is an error before the folder is made
        return RayEngine(args.address, args.workers)
    from tissuesim.sweep import LocalEngine

    return LocalEngine(args.workers)


def _population(rows: list[dict], folder) -> Path:
    from tissuesim import population
    from tissuesim.outputs import write_json

    path = folder.root / "population.json"
    write_json(path, population.summarise(rows))
    return path


def _dry_run(args, spec, folder) -> int:
    finished = folder.finished(list(spec.tasks)) if folder.runs.is_dir() else {}
    runs = [
        {
            "task_id": t.id,
            "index": t.index,
            "seed": t.seed,
            "finished": t.id in finished,
            "run": t.label,
            "inputs": t.inputs,
        }
        for t in spec.tasks
    ]
    if args.json:
        print(json.dumps({"spec": str(spec.path), "kind": spec.kind, "runs": runs}, indent=2))
    else:
        for r in runs:
            print(f"{r['task_id']} {'done' if r['finished'] else 'todo'} {r['run']}")
        print(f"{len(runs)} runs, {sum(r['finished'] for r in runs)} finished")
    return 0


def _report(args, spec, folder) -> int:
    from tissuesim.outputs import Transaction, check_folder
    from tissuesim.sweep import report, table

    if not folder.table.is_file():
        raise OutputError(f"{folder.table}: no table yet (run the sweep first)")
    rows = table.read(folder.table)
    out = folder.root / "report"
    if out.exists() and not out.is_dir():
        raise OutputError(f"{out}: exists and is not a folder")
    check_folder(out if out.is_dir() else folder.root)
    metric = args.metric or "peak_force_N"
    if spec.kind == "command" and not any(
        isinstance(r.get(f"out.{metric}"), int | float) for r in rows
    ):
        names = sorted(k[4:] for k in (rows[0] if rows else {}) if k.startswith("out."))
        raise OptionError(
            f"--metric {metric}: no numeric output of that name in the table "
            f"(outputs: {', '.join(names[:12]) or 'none'}{', ...' if len(names) > 12 else ''})"
        )
    made = not out.is_dir()
    out.mkdir(exist_ok=True)
    try:
        with Transaction() as tx:
            if spec.kind == "population":
                from tissuesim import population

                files = report.population_report(population.summarise(rows), out, tx)
            else:
                files = report.command_report(rows, spec.swept, metric, out, tx)
    except BaseException:
        if made:
            out.rmdir()
        raise
    if args.json:
        print(json.dumps({"table": str(folder.table), "plots": [str(f) for f in files]}, indent=2))
    else:
        print(f"{len(files)} plots -> {out}" if files else "nothing swept to plot")
    return 0
