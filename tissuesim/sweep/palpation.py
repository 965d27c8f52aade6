"""The palpation benchmark's runs as sweep tasks, on local processes or Ray.

Each (strategy, phantom, seed) run of :func:`tissuesim.active.bench.run_bench` becomes a
:class:`~tissuesim.sweep.task.Task` whose runner (:func:`run_task`) is the benchmark's
own :func:`~tissuesim.active.bench.run_one`; the rows are the in-process ones
(:func:`~tissuesim.active.bench.bench_row`), in the same order.
"""

import os

from tissuesim.active.bench import bench_row, run_one, runs
from tissuesim.active.phantoms import Phantom
from tissuesim.active.press import PressSetup
from tissuesim.sweep.task import RunResult, Task

RUNNER = "tissuesim.sweep.palpation:run_task"
"""The runner of one benchmark run (:func:`run_task`)."""


def run_bench_on(
    engine,
    strategies: list[str],
    phantoms: list[Phantom],
    seeds: int,
    setup: PressSetup | None = None,
    budget: int | None = None,
    progress=None,
) -> list[dict]:
    """:func:`tissuesim.active.bench.run_bench` on ``engine``
    (:class:`~tissuesim.sweep.LocalEngine` or :class:`~tissuesim.sweep.RayEngine`)."""
    setup = setup or PressSetup()
    by_name = {p.name: p for p in phantoms}
    tasks = [
        Task(
            RUNNER,
            {"strategy": name, "phantom": ph.name, "seed": seed, "budget": budget},
            seed,
            index,
            os.getcwd(),
            f"{name}/{ph.name}/{seed}",
            {"setup": setup},
        )
        for index, name, ph, seed in runs(strategies, phantoms, seeds)
    ]
    rows: dict[int, dict] = {}

    def done(task: Task, outcome) -> None:
        if outcome.status == "interrupted":  # a signal stopped it: not a result
            return
        i = task.inputs
        rows[task.index] = bench_row(
            task.index,
            i["strategy"],
            by_name[i["phantom"]],
            task.seed,
            outcome.status,
            outcome.error,
            outcome.outputs,
            outcome.wall_time_s,
            outcome.host,
        )
        if progress is not None:
            progress(rows[task.index])

    engine.run(tasks, done)
    return [rows[i] for i in sorted(rows)]


def run_task(task: Task, folder) -> RunResult:
    """One run (worker side; ``folder`` unused: a run writes no file)."""
    from tissuesim.active.phantoms import phantoms

    i = task.inputs
    phantom = phantoms(i["phantom"])[0]
    out = run_one(i["strategy"], phantom, task.seed, task.payload["setup"], i["budget"])
    return RunResult("ok", outputs=out)
