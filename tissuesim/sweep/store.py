"""The folder of a sweep: its table, its spec and one folder per run.

::

    DIR/table.parquet        every finished run of the spec (rebuilt at the end)
    DIR/spec.toml            the spec the table was made from
    DIR/runs/<task id>/      the run's files (CSV, summary.json, stderr.txt...) and row.json

A run is finished when its ``row.json`` exists: it is written last, atomically, after the
run's files, so a sweep killed at any moment leaves only whole runs behind, and a restart
skips exactly those.

Every file is written through a temporary beside it (:func:`tissuesim.outputs.atomic_path`:
``.<name>.<8 random characters><suffix>``), which a ``kill -9`` leaves behind; a sweep
holds a lock on its folder while it runs (:meth:`SweepFolder.lock`: one sweep at a time
per folder, released by the kernel however the process ends), so the next sweep there
knows that every such temporary is stale and removes it.
"""

import contextlib
import fcntl
import json
import os
import re
from collections.abc import Iterator
from pathlib import Path

from tissuesim.errors import OutputError
from tissuesim.outputs import atomic_path, check_folder, write_json
from tissuesim.sweep import table
from tissuesim.sweep.task import Outcome, Task

TABLE = "table.parquet"
SPEC = "spec.toml"
ROW = "row.json"

_TEMPORARY = re.compile(r"^\.(?P<dest>.+)\.[a-z0-9_]{8}(?P<suffix>(\.[^.]*)?)$")
"""A temporary of :class:`tissuesim.outputs.Transaction` (``tempfile.mkstemp``'s 8 characters)."""


def is_temporary(path: Path) -> bool:
    """Whether ``path`` is the name :func:`tissuesim.outputs.atomic_path` gives a temporary."""
    m = _TEMPORARY.match(path.name)
    return m is not None and Path(m["dest"]).suffix == m["suffix"]


class SweepFolder:
    """The sweep's folder at ``root``."""

    def __init__(self, root: str | Path):
        self.root = Path(root)
        self.runs = self.root / "runs"
        self.table = self.root / TABLE

    def check(self, make_parent: bool = False) -> None:
        """Fail before any run unless the folder exists and takes files, or can be made in
        a folder that exists (or, with ``make_parent``, in one that can be made there)."""
        if self.root.exists():
            if not self.root.is_dir():
                raise OutputError(f"{self.root}: exists and is not a folder")
            check_folder(self.root)
            if self.runs.exists() and not self.runs.is_dir():
                raise OutputError(f"{self.runs}: exists and is not a folder")
            return
        parent = self.root.parent
        if make_parent and not parent.exists():
            parent = parent.parent
        if parent.exists() and not parent.is_dir():
            raise OutputError(f"{parent}: exists and is not a folder")
        check_folder(parent)  # "does not exist" for a folder that is not there

    @contextlib.contextmanager
    def lock(self) -> Iterator[None]:
        """Hold the folder for one sweep (an advisory ``flock`` on the folder itself, so no
        lock file is left behind), or an :class:`OutputError` if another sweep holds it.
        Inside, :meth:`remove_stale` is safe: no live sweep writes here."""
        self.root.mkdir(parents=True, exist_ok=True)
        fd = os.open(self.root, os.O_RDONLY)
        try:
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                raise OutputError(f"{self.root}: another sweep is running in this folder") from None
            yield
        finally:
            os.close(fd)  # releases the lock

    def remove_stale(self) -> list[Path]:
        """Delete the temporaries a killed sweep left (in the folder and every run's
        folder); call it holding :meth:`lock`. Returns what it removed."""
        folders = [self.root]
        if self.runs.is_dir():
            folders += [p for p in self.runs.iterdir() if p.is_dir()]
        removed = []
        for folder in folders:
            for p in folder.iterdir():
                if p.name.startswith(".") and is_temporary(p) and p.is_file():
                    with contextlib.suppress(FileNotFoundError):
                        p.unlink()
                        removed.append(p)
        return removed

    def create(self, spec_text: str) -> None:
        self.runs.mkdir(parents=True, exist_ok=True)
        with atomic_path(self.root / SPEC) as tmp:
            tmp.write_text(spec_text)

    def finished(self, tasks: list[Task]) -> dict[str, dict]:
        """Rows of the runs of ``tasks`` already finished, by task id."""
        out = {}
        for t in tasks:
            path = self.runs / t.id / ROW
            if path.is_file():
                try:
                    row = json.loads(path.read_text())
                except (OSError, json.JSONDecodeError):
                    continue  # unreadable: run it again
                row["index"] = t.index  # the spec may have been reordered since
                out[t.id] = row
        return out

    def save(self, task: Task, outcome: Outcome) -> dict:
        """Store a finished run: its files first, then its row (the mark of a whole run)."""
        folder = self.runs / task.id
        folder.mkdir(parents=True, exist_ok=True)
        (folder / ROW).unlink(missing_ok=True)  # a run done again is unfinished until saved
        for name, data in outcome.files.items():
            with atomic_path(folder / name) as tmp:
                tmp.write_bytes(data)
        row = table.row(task, outcome)
        write_json(folder / ROW, row)
        return row

    def write_table(self, rows: list[dict], metadata: dict, inputs: list[dict] | None = None):
        """Write the table of ``rows``; ``inputs`` (every task's) fix its ``in.*`` types."""
        table.write(self.table, rows, metadata, inputs)
