"""Files at the edge: SI force-curve CSVs and atomic output.

Every output is written to a temporary file beside its destination and renamed
into place, so an error never leaves a half-written file behind.
"""

import contextlib
import csv
import os
import tempfile
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from tissuesim.errors import DataFileError, ProtocolError

SI_HEADER = ("time_s", "depth_m", "force_N")


@dataclass(frozen=True, eq=False)
class Curve:
    """A force curve: times [s], depths [m], forces [N] (``f`` may be None)."""

    t: np.ndarray
    x: np.ndarray
    f: np.ndarray | None
    source: str = ""


@contextlib.contextmanager
def atomic_path(path: str | Path) -> Iterator[Path]:
    """Yield a temporary path; on success rename it to ``path``, else delete it."""
    dest = Path(path)
    if not dest.parent.exists() or not dest.parent.is_dir():
        raise DataFileError(f"{dest}: folder {dest.parent} does not exist")
    fd, tmp = tempfile.mkstemp(prefix=f".{dest.name}.", suffix=dest.suffix, dir=dest.parent)
    os.close(fd)
    try:
        yield Path(tmp)
        os.replace(tmp, dest)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


def check_writable(path: str | Path) -> None:
    """Fail before a long run if ``path`` cannot be created."""
    dest = Path(path)
    if not dest.parent.is_dir():
        raise DataFileError(f"{dest}: folder {dest.parent} does not exist")
    if dest.is_dir():
        raise DataFileError(f"{dest}: is a folder, not a file")
    if not os.access(dest.parent, os.W_OK):
        raise DataFileError(f"{dest}: folder {dest.parent} is not writable")


def write_csv(path: str | Path, columns: dict[str, np.ndarray]) -> None:
    """Write equal-length columns (header = keys) atomically, full precision."""
    names = list(columns)
    data = np.column_stack([np.asarray(columns[n], dtype=float) for n in names])
    with atomic_path(path) as tmp:
        np.savetxt(tmp, data, delimiter=",", header=",".join(names), comments="", fmt="%.10g")


def read_si_curve(path: str | Path, require_force: bool = True) -> Curve:
    """Read a ``time_s,depth_m,force_N`` CSV (the format ``simulate`` writes).

    Extra columns are ignored; ``force_N`` may be absent when not required.

    Raises:
        DataFileError: missing file or column, non-numeric or empty data.
        ProtocolError: NaN/inf values or time not strictly increasing.
    """
    p = Path(path)
    if not p.is_file():
        raise DataFileError(f"{p}: no such file")
    try:
        with p.open(newline="") as fh:
            rows = list(csv.reader(fh))
    except (OSError, UnicodeDecodeError) as exc:
        raise DataFileError(f"{p}: cannot read ({exc})") from None
    rows = [r for r in rows if r and any(c.strip() for c in r)]
    if not rows:
        raise DataFileError(f"{p}: file is empty")
    header = [c.strip() for c in rows[0]]
    needed = list(SI_HEADER if require_force else SI_HEADER[:2])
    missing = [c for c in needed if c not in header]
    if missing:
        raise DataFileError(
            f"{p}: missing column {missing[0]!r} (header must contain {','.join(needed)}; "
            f"found {','.join(header)})"
        )
    if len(rows) < 3:
        raise DataFileError(f"{p}: needs at least 2 data rows, found {len(rows) - 1}")
    cols = {name: header.index(name) for name in SI_HEADER if name in header}
    data = {}
    for name, j in cols.items():
        values = []
        for i, row in enumerate(rows[1:], start=2):
            try:
                values.append(float(row[j]))
            except (ValueError, IndexError):
                cell = row[j] if j < len(row) else ""
                raise DataFileError(
                    f"{p}: line {i}, column {name!r}: {cell!r} is not a number"
                ) from None
        data[name] = np.array(values)
    for name, values in data.items():
        if not np.all(np.isfinite(values)):
            i = int(np.argmax(~np.isfinite(values))) + 2
            raise ProtocolError(f"{p}: line {i}, column {name!r} is not finite")
    t = data["time_s"]
    if not np.all(np.diff(t) > 0):
        i = int(np.argmax(np.diff(t) <= 0)) + 3
        raise ProtocolError(f"{p}: line {i}: time_s does not increase strictly")
    return Curve(t=t, x=data["depth_m"], f=data.get("force_N"), source=str(p))


# measured-machine format: metadata lines, then "Time (s),Compression (mm),Load (N),..."
_MEASURED_COLUMNS = {"Time (s)": 1.0, "Compression (mm)": 1e-3, "Load (N)": 1.0}


def read_measured_curve(path: str | Path) -> Curve:
    """Read a testing-machine export (e.g. the shared Ecoflex 00-30 ramp), converted to SI.

    Metadata lines before the header are skipped; the header must hold the
    columns ``Time (s)``, ``Compression (mm)`` (positive = compressing) and
    ``Load (N)`` (positive = compressive). Depth is converted mm -> m.

    Raises:
        DataFileError: no header with those columns, non-numeric data, too few rows.
        ProtocolError: NaN/inf values or time not strictly increasing.
    """
    p = Path(path)
    if not p.is_file():
        raise DataFileError(f"{p}: no such file")
    try:
        lines = p.read_text().splitlines()
    except (OSError, UnicodeDecodeError) as exc:
        raise DataFileError(f"{p}: cannot read ({exc})") from None
    start = next((i for i, line in enumerate(lines) if line.startswith("Time (s)")), None)
    if start is None:
        raise DataFileError(
            f"{p}: no header with columns {', '.join(_MEASURED_COLUMNS)} (measured-machine format)"
        )
    header = [c.strip() for c in lines[start].split(",")]
    missing = [c for c in _MEASURED_COLUMNS if c not in header]
    if missing:
        raise DataFileError(f"{p}: missing column {missing[0]!r} in the header")
    rows = [line.split(",") for line in lines[start + 1 :] if line.strip()]
    if len(rows) < 2:
        raise DataFileError(f"{p}: needs at least 2 data rows, found {len(rows)}")
    cols = {}
    for name, factor in _MEASURED_COLUMNS.items():
        j = header.index(name)
        values = []
        for i, row in enumerate(rows, start=start + 2):
            try:
                values.append(float(row[j]) * factor)
            except (ValueError, IndexError):
                raise DataFileError(f"{p}: line {i}, column {name!r} is not a number") from None
        cols[name] = np.array(values)
    t, x, f = cols["Time (s)"], cols["Compression (mm)"], cols["Load (N)"]
    for name, values in (("Time (s)", t), ("Compression (mm)", x), ("Load (N)", f)):
        if not np.all(np.isfinite(values)):
            i = int(np.argmax(~np.isfinite(values))) + start + 2
            raise ProtocolError(f"{p}: line {i}, column {name!r} is not finite")
    if not np.all(np.diff(t) > 0):
        i = int(np.argmax(np.diff(t) <= 0)) + start + 3
        raise ProtocolError(f"{p}: line {i}: time does not increase strictly")
    return Curve(t=t, x=x, f=f, source=str(p))


def describe_curve(curve: Curve) -> dict:
    """What a reader read: rows, duration [s], median sampling rate [Hz], peaks [N], [m]."""
    dt = np.diff(curve.t)
    return {
        "file": curve.source,
        "rows": int(curve.t.size),
        "duration_s": float(curve.t[-1] - curve.t[0]),
        "sampling_rate_Hz": float(1.0 / np.median(dt)),
        "peak_force_N": None if curve.f is None else float(np.max(np.abs(curve.f))),
        "peak_depth_m": float(np.max(curve.x)),
    }
