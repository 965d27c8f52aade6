"""Measured force curves: the :class:`Curve` record and the readers of its two file
formats (SI CSV ``time_s,depth_m,force_N``, and the testing machine's export in mm).

Every reader checks what it reads (numbers, finite values, time strictly increasing)
and names the file, line and column of the first fault.
"""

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


def read_si_curve(path: str | Path, require_force: bool = True) -> Curve:
    """Read a ``time_s,depth_m,force_N`` CSV (the format ``simulate`` writes).

    Extra columns are ignored; ``force_N`` may be absent when not required.

    Raises:
        DataFileError: missing file or column, non-numeric or empty data.
        ProtocolError: NaN/inf values or time not strictly increasing.
    """
    p, lines = _read_lines(path)
    if not lines:
        raise DataFileError(f"{p}: file is empty")
    needed = SI_HEADER if require_force else SI_HEADER[:2]
    present = [c.strip() for c in lines[0].split(",")]
    wanted = {name: 1.0 for name in SI_HEADER if name in needed or name in present}
    data = _columns(p, lines, 0, wanted, f"header must contain {','.join(needed)}")
    return Curve(t=data["time_s"], x=data["depth_m"], f=data.get("force_N"), source=str(p))


# measured-machine format: metadata lines, then "Time (s),Compression (mm),Load (N),..."
_MEASURED_COLUMNS = {"Time (s)": 1.0, "Compression (mm)": 1e-3, "Load (N)": 1.0}


def read_measured_curve(path: str | Path, require_force: bool = True) -> Curve:
    """Read a testing-machine export (e.g. the shared Ecoflex 00-30 ramp), converted to SI.

    Metadata lines before the header are skipped; the header must hold the
    columns ``Time (s)``, ``Compression (mm)`` (positive = compressing) and
    ``Load (N)`` (positive = compressive; may be absent when not required: a depth
    history). Depth is converted mm -> m.

    Raises:
        DataFileError: no header with those columns, non-numeric data, too few rows.
        ProtocolError: NaN/inf values or time not strictly increasing.
    """
    p, lines = _read_lines(path)
    start = next((i for i, line in enumerate(lines) if line.startswith("Time (s)")), None)
    if start is None:
        raise DataFileError(
            f"{p}: no header with columns {', '.join(_MEASURED_COLUMNS)} (measured-machine format)"
        )
    wanted = dict(_MEASURED_COLUMNS)
    present = [c.strip() for c in lines[start].split(",")]
    if not require_force and "Load (N)" not in present:
        del wanted["Load (N)"]
    data = _columns(p, lines, start, wanted, "measured-machine format")
    return Curve(
        t=data["Time (s)"], x=data["Compression (mm)"], f=data.get("Load (N)"), source=str(p)
    )


def read_curve(path: str | Path, require_force: bool = True) -> Curve:
    """Read a measured force curve in either format, told apart by its first line.

    ``time_s,...`` starts an SI CSV (:func:`read_si_curve`); anything else is
    taken for a testing-machine export (:func:`read_measured_curve`). Without
    ``require_force`` the force column may be absent (a depth history: ``f`` None).
    """
    p, lines = _read_lines(path)
    if not lines:
        raise DataFileError(f"{p}: file is empty")
    if lines[0].lstrip().startswith("time_s"):
        return read_si_curve(p, require_force)
    if not any(line.startswith("Time (s)") for line in lines):
        si = ",".join(SI_HEADER if require_force else SI_HEADER[:2])
        machine = ",".join(_MEASURED_COLUMNS if require_force else list(_MEASURED_COLUMNS)[:2])
        raise DataFileError(
            f"{p}: neither an SI CSV (first line {si}) nor a testing-machine export (a header "
            f"line {machine}); its first line is {lines[0][:40]!r}"
        )
    return read_measured_curve(p, require_force)


def _read_lines(path: str | Path) -> tuple[Path, list[str]]:
    """The file's non-blank lines, or one clear error."""
    p = Path(path)
    if not p.is_file():
        raise DataFileError(f"{p}: no such file")
    try:
        text = p.read_text()
    except (OSError, UnicodeDecodeError) as exc:
        raise DataFileError(f"{p}: cannot read ({exc})") from None
    return p, [line for line in text.splitlines() if line.strip()]


def _columns(
    p: Path, lines: list[str], start: int, wanted: dict[str, float], hint: str
) -> dict[str, np.ndarray]:
    """Columns ``wanted`` (name -> factor to SI) below the header at ``lines[start]``.

    The first wanted column is time: it must increase strictly. Line numbers
    in messages count non-blank lines from 1.
    """
    header = [c.strip() for c in lines[start].split(",")]
    missing = [c for c in wanted if c not in header]
    if missing:
        raise DataFileError(
            f"{p}: missing column {missing[0]!r} ({hint}; found {','.join(header)})"
        )
    rows = [line.split(",") for line in lines[start + 1 :]]
    if len(rows) < 2:
        raise DataFileError(f"{p}: needs at least 2 data rows, found {len(rows)}")
    first = start + 2  # line number of the first data row
    data = {}
    for name, factor in wanted.items():
        j = header.index(name)
        values = []
        for i, row in enumerate(rows, start=first):
            try:
                values.append(float(row[j]) * factor)
            except (ValueError, IndexError):
                cell = row[j].strip() if j < len(row) else ""
                raise DataFileError(
                    f"{p}: line {i}, column {name!r}: {cell!r} is not a number"
                ) from None
        values = np.array(values)
        if not np.all(np.isfinite(values)):
            i = int(np.argmax(~np.isfinite(values))) + first
            raise ProtocolError(f"{p}: line {i}, column {name!r} is not finite")
        data[name] = values
    time_name = next(iter(wanted))
    if not np.all(np.diff(data[time_name]) > 0):
        i = int(np.argmax(np.diff(data[time_name]) <= 0)) + first + 1
        raise ProtocolError(f"{p}: line {i}: {time_name} does not increase strictly")
    return data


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
