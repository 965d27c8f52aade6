"""Benchmark sweep throughput (tasks per minute) against the number of workers, local and Ray.

The same sweep for every setting: ``--tasks`` palpations by the PSM (``--grid`` nodes a
side, 4 mm at rates spread over 100..750 mm/min, held ``--hold``), CSV kept, run by
:func:`tissuesim.sweep.run_sweep` into a fresh folder on the local process pool and on a
local Ray instance (started by the engine for each setting, with as many CPUs as
workers), with 1 and 2 workers.

Per setting: the wall time of the whole sweep (worker start-up included) and the
throughput once every worker has finished its first run (start-up excluded: from the
first completion to the last). Goal (issue 15): >= 1.8x from 1 to 2 workers. Each
setting runs alone: run it on a quiet machine. Prints and saves JSON.
"""

import argparse
import io
import json
import tempfile
import time
from pathlib import Path

import numpy as np

from tissuesim.machine import describe as describe_machine
from tissuesim.outputs import write_json
from tissuesim.sweep import LocalEngine, RayEngine, SweepFolder, load, run_sweep
from tissuesim.sweep.progress import Progress

OUT = Path(__file__).resolve().parent / "results" / "bench_sweep.json"
GOAL = 1.8


class Clock(Progress):
    """A silent progress that records when each run ends [s, monotonic]."""

    def __init__(self, total: int):
        super().__init__(total, 0, stream=io.StringIO())
        self.times: list[float] = []

    def update(self, status: str) -> None:
        super().update(status)
        self.times.append(time.monotonic())


def spec_text(tasks: int, grid: int, hold: str) -> str:
    rates = [f"{r:.4g}mm/min" for r in np.linspace(100.0, 750.0, tasks)]
    return (
        'command = "palpate"\nseed = 0\n[options]\n'
        f'grid = {grid}\nhold = "{hold}"\n[grid]\nrate = {json.dumps(rates)}\n'
    )


def one(spec_path: Path, engine, workdir: Path) -> dict:
    spec = load(spec_path)
    clock = Clock(len(spec.tasks))
    t0 = time.monotonic()
    summary = run_sweep(
        list(spec.tasks), engine, SweepFolder(workdir), spec.text, {}, progress=clock
    )
    wall = time.monotonic() - t0
    n = len(clock.times)
    warm = (
        (n - engine.workers) / (clock.times[-1] - clock.times[engine.workers - 1])
        if n > engine.workers and clock.times[-1] > clock.times[engine.workers - 1]
        else None
    )
    return {
        "engine": engine.name,
        "workers": engine.workers,
        "tasks": summary.tasks,
        "failed": summary.failed,
        "wall_s": wall,
        "tasks_per_min": 60.0 * n / wall,
        "tasks_per_min_after_start_up": None if warm is None else 60.0 * warm,
        "median_task_s": float(np.median([r["wall_time_s"] for r in summary.rows])),
    }


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--tasks", type=int, default=24, help="palpations per sweep (default 24)")
    p.add_argument("--grid", type=int, default=16, help="nodes per side (default 16)")
    p.add_argument("--hold", default="2s", help="hold after the ramp (default 2s)")
    p.add_argument("--engines", default="local,ray", help="engines (default local,ray)")
    p.add_argument("--workers", default="1,2", help="worker counts (default 1,2)")
    p.add_argument("--out", type=Path, default=OUT, help=f"JSON results (default {OUT})")
    args = p.parse_args()
    counts = [int(w) for w in args.workers.split(",")]
    engines = args.engines.split(",")
    results = []
    with tempfile.TemporaryDirectory() as tmp:
        spec = Path(tmp) / "bench.toml"
        spec.write_text(spec_text(args.tasks, args.grid, args.hold))
        for name in engines:
            for w in counts:
                # a fresh local Ray for each setting, as the local pool starts fresh workers
                engine = LocalEngine(w) if name == "local" else RayEngine(workers=w)
                r = one(spec, engine, Path(tmp) / f"{name}-{w}")
                results.append(r)
                print(
                    f"{name:5s} {w} workers: {r['tasks_per_min']:.1f} tasks/min "
                    f"({r['tasks_per_min_after_start_up'] or float('nan'):.1f} after "
                    f"start-up), median task {r['median_task_s']:.2f} s"
                )
    speedups = {}
    for name in engines:
        by = {r["workers"]: r for r in results if r["engine"] == name}
        if 1 in by and 2 in by:
            speedups[name] = {
                "total": by[2]["tasks_per_min"] / by[1]["tasks_per_min"],
                "after_start_up": (by[2]["tasks_per_min_after_start_up"] or float("nan"))
                / (by[1]["tasks_per_min_after_start_up"] or float("nan")),
            }
            print(
                f"{name}: {speedups[name]['total']:.2f}x from 1 to 2 workers "
                f"({speedups[name]['after_start_up']:.2f}x after start-up; goal {GOAL}x)"
            )
    write_json(
        args.out,
        {
            "benchmark": "sweep throughput against workers",
            "goal_speedup_1_to_2": GOAL,
            "settings": {
                "tasks": args.tasks,
                "grid": args.grid,
                "hold": args.hold,
                "command": "palpate (PSM, flat punch, 4 mm, 100..750 mm/min)",
            },
            "machine": describe_machine(),
            "results": results,
            "speedup_1_to_2": speedups,
        },
    )
    print(f"-> {args.out}")


if __name__ == "__main__":
    main()
