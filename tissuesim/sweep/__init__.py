"""Sweeps: many independent runs from one declarative spec, locally or on Ray.

- :mod:`~tissuesim.sweep.spec` reads a TOML spec into tasks (with
  :mod:`~tissuesim.sweep.design`: grid, cases, seeded random draws);
- :mod:`~tissuesim.sweep.task`: a run's inputs, stable id and seed;
  :mod:`~tissuesim.sweep.cli_task` runs a tissuesim command (palpate: its job) as a task,
  :mod:`tissuesim.population` a fit of measured specimens;
- :mod:`~tissuesim.sweep.worker` runs a task in a worker process, sent there by
  :mod:`~tissuesim.sweep.local` (a process pool) or :mod:`~tissuesim.sweep.ray_engine`;
- :mod:`~tissuesim.sweep.run` skips finished runs and keeps every row in the folder of
  :mod:`~tissuesim.sweep.store`, whose table is :mod:`~tissuesim.sweep.table` (Parquet);
- :mod:`~tissuesim.sweep.report` draws the standard plots.
"""

from tissuesim.sweep.design import Design
from tissuesim.sweep.local import LocalEngine
from tissuesim.sweep.ray_engine import RayEngine
from tissuesim.sweep.run import Summary, run_sweep
from tissuesim.sweep.spec import Spec, load
from tissuesim.sweep.store import SweepFolder
from tissuesim.sweep.task import Outcome, RunResult, SpecError, Task

__all__ = [
    "Design",
    "LocalEngine",
    "Outcome",
    "RayEngine",
    "RunResult",
    "Spec",
    "SpecError",
    "Summary",
    "SweepFolder",
    "Task",
    "load",
    "run_sweep",
]
