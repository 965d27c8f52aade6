"""Running a sweep: skip what is finished, run the rest on an engine, keep every row.

Each run's row is saved as soon as it ends, so stopping the sweep at any moment (Ctrl-C,
SIGTERM, a killed machine) loses only the runs in progress; the table is rewritten from
the saved rows every ``TABLE_EVERY_S`` and when the sweep ends (not when a signal stops
it: like every command, a stopped sweep writes no output, and its restart rebuilds the
table from the saved rows).
"""

import time
from dataclasses import dataclass

from tissuesim.stopping import stop_signal
from tissuesim.sweep.progress import Progress
from tissuesim.sweep.store import SweepFolder
from tissuesim.sweep.task import Outcome, Task

TABLE_EVERY_S = 30.0
"""[s] how often a running sweep refreshes its table."""


@dataclass(frozen=True)
class Summary:
    """What a sweep did: ``tasks`` in the spec, ``skipped`` (finished before), ``ran``,
    of which ``failed``; ``rows`` of the table; wall time [s]."""

    tasks: int
    skipped: int
    ran: int
    failed: int
    rows: list
    wall_time_s: float

    @property
    def failed_rows(self) -> list[dict]:
        return [r for r in self.rows if r["status"] == "failed"]


def run_sweep(
    tasks: list[Task],
    engine,
    folder: SweepFolder,
    spec_text: str,
    metadata: dict,
    retry_failed: bool = False,
    progress: Progress | None = None,
) -> Summary:
    """Run the unfinished ``tasks`` on ``engine`` and write the table of all of them.

    Args:
        engine: :class:`~tissuesim.sweep.local.LocalEngine` or
            :class:`~tissuesim.sweep.ray_engine.RayEngine`.
        retry_failed: run failed rows again (otherwise a finished row is final).
        metadata: stored in the table's schema.
    """
    start = time.perf_counter()
    with folder.lock():  # one sweep per folder: what a killed one left is stale
        folder.remove_stale()
        folder.create(spec_text)
        return _run(tasks, engine, folder, metadata, retry_failed, progress, start)


def _run(tasks, engine, folder, metadata, retry_failed, progress, start) -> Summary:
    rows = folder.finished(tasks)
    todo = [
        t for t in tasks if t.id not in rows or (retry_failed and rows[t.id]["status"] == "failed")
    ]
    skipped = len(tasks) - len(todo)
    progress = progress or Progress(len(tasks), skipped)
    ran = {"n": 0, "failed": 0, "table_at": time.monotonic()}
    inputs = [t.inputs for t in tasks]  # the spec fixes the in.* columns and their types

    def ordered() -> list[dict]:
        return [rows[t.id] for t in tasks if t.id in rows]

    def done(task: Task, outcome: Outcome) -> None:
        if outcome.status == "interrupted":  # stopped by a signal: not a result
            return
        rows[task.id] = folder.save(task, outcome)
        ran["n"] += 1
        ran["failed"] += outcome.status == "failed"
        progress.update(outcome.status)
        if time.monotonic() - ran["table_at"] > TABLE_EVERY_S:
            folder.write_table(ordered(), metadata, inputs)
            ran["table_at"] = time.monotonic()

    try:
        engine.run(todo, done)
    finally:
        progress.close()
        if stop_signal() is None:  # a signal discards outputs; the rows stay for a restart
            folder.write_table(ordered(), metadata, inputs)
    return Summary(
        len(tasks), skipped, ran["n"], ran["failed"], ordered(), time.perf_counter() - start
    )
