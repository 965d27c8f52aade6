"""The results table: one row per run, one columnar Parquet file (pyarrow).

Columns, in this order:

- ``task_id``, ``index`` (design order), ``status`` (``ok`` or ``failed``), ``error``
  (the failed run's error line), ``seed``;
- ``in.<option>``: every input of the run;
- ``out.<key>``: the run's summary outputs, flattened (``out.grid.cell_m``);
- ``wall_time_s``, ``host`` and ``version.<package>``: what the run ran on.

Column types are fixed by the spec, not by the outcomes (:func:`build`): tables of two
sweeps concatenate. Lists and mixed values are stored as JSON text.
:func:`machine_columns` names the columns
that measure the machine rather than the model (wall times, host): two runs of one spec
agree on every other column.
"""

import json
import re
from pathlib import Path

from tissuesim.outputs import atomic_path
from tissuesim.sweep.task import Outcome, Task

HEAD = ("task_id", "index", "status", "error", "seed")
MACHINE = ("wall_time_s", "host")
_TIMING = re.compile(r"(wall_time|solve_time|us_per_step|real_time_factor)")
"""Summary outputs that time the run (``wall_time_s``, ``lmi_solve_time_s``...)."""


def row(task: Task, outcome: Outcome) -> dict:
    """The table row of a finished run (JSON values)."""
    out = {
        "task_id": task.id,
        "index": task.index,
        "status": outcome.status,
        "error": outcome.error,
        "seed": task.seed,
    }
    out.update({f"in.{k}": v for k, v in task.inputs.items()})
    out.update({f"out.{k}": v for k, v in sorted(outcome.outputs.items())})
    out.update({"wall_time_s": outcome.wall_time_s, "host": outcome.host})
    out.update({f"version.{k}": v for k, v in sorted(outcome.versions.items())})
    return out


def machine_columns(names) -> list[str]:
    """The columns among ``names`` that depend on the machine and the moment, not on the
    inputs: wall time, host and the timings inside the summaries."""
    return [n for n in names if n in MACHINE or (n.startswith("out.") and _TIMING.search(n))]


FIXED = {
    "task_id": "string",
    "index": "int64",
    "status": "string",
    "error": "string",
    "seed": "int64",
    "wall_time_s": "float64",
    "host": "string",
}
"""Types of the columns every table has, whatever the runs did (``version.*``: string)."""


def kind(values) -> str:
    """The column type of ``values`` (JSON values, None for missing): ``bool``,
    ``float64`` (any numbers, whole ones too: a summary may print ``0`` for a float),
    ``string``, ``json`` (lists, mixtures: JSON text) or ``null`` (no value at all)."""
    present = [v for v in values if v is not None]
    if not present:
        return "null"
    if all(isinstance(v, bool) for v in present):
        return "bool"
    if all(isinstance(v, int | float) and not isinstance(v, bool) for v in present):
        return "float64"
    if all(isinstance(v, str) for v in present):
        return "string"
    return "json"


def _column(values: list, type_: str):
    import pyarrow as pa

    if type_ == "json":
        return pa.array([None if v is None else json.dumps(v) for v in values], pa.string())
    if type_ == "float64":
        return pa.array([None if v is None else float(v) for v in values], pa.float64())
    arrow = {"bool": pa.bool_(), "int64": pa.int64(), "string": pa.string(), "null": pa.null()}
    return pa.array(values, arrow[type_])


def build(rows: list[dict], inputs: list[dict] | None = None):
    """A pyarrow table of ``rows`` (sorted by ``index``), columns in the order above.

    Column types are fixed by what the columns are, never by how the runs went: the head
    and machine columns always have the types of :data:`FIXED` (``error`` is a string,
    null when the run was ok); ``in.*`` columns take their names and types from
    ``inputs`` (every task of the spec, finished or not: default the rows' own); ``out.*``
    columns from :func:`kind`.
    """
    import pyarrow as pa

    rows = sorted(rows, key=lambda r: r["index"])
    inputs = (
        inputs
        if inputs is not None
        else [{k[3:]: v for k, v in r.items() if k.startswith("in.")} for r in rows]
    )
    types = dict(FIXED)
    names = list(HEAD)
    for name in dict.fromkeys(k for i in inputs for k in i):
        names.append(f"in.{name}")
        types[f"in.{name}"] = kind([i.get(name) for i in inputs])
    outs = sorted({k for r in rows for k in r if k.startswith("out.")})
    names += outs
    types.update({n: kind([r.get(n) for r in rows]) for n in outs})
    versions = sorted({k for r in rows for k in r if k.startswith("version.")})
    names += [*MACHINE, *versions]
    types.update(dict.fromkeys(versions, "string"))
    return pa.table({n: _column([r.get(n) for r in rows], types[n]) for n in names})


def write(path: Path, rows: list[dict], metadata: dict, inputs: list[dict] | None = None) -> None:
    """Write the table atomically, with ``metadata`` (JSON) in the Parquet schema
    (``inputs``: :func:`build`)."""
    import pyarrow.parquet as pq

    table = build(rows, inputs)
    table = table.replace_schema_metadata({"tissuesim.sweep": json.dumps(metadata)})
    with atomic_path(path) as tmp:
        pq.write_table(table, tmp)


def read(path: Path) -> list[dict]:
    """The rows of a table file (JSON text columns left as text)."""
    import pyarrow.parquet as pq

    return pq.read_table(path).to_pylist()
