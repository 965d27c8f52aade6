"""Files at the edge: SI force-curve CSVs and atomic output.

Every output is written to a temporary file beside its destination and renamed
into place, so an error never leaves a half-written file behind. Character
devices and FIFOs (``/dev/null``, a pipe) are written in place, never renamed
over; a failed write (no space left, ``/dev/full``) is an error.
"""

import contextlib
import math
import os
import stat
import tempfile
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from tissuesim.errors import DataFileError, OutputError, ProtocolError

SI_HEADER = ("time_s", "depth_m", "force_N")


@dataclass(frozen=True, eq=False)
class Curve:
    """A force curve: times [s], depths [m], forces [N] (``f`` may be None)."""

    t: np.ndarray
    x: np.ndarray
    f: np.ndarray | None
    source: str = ""


class Transaction:
    """The outputs of one run, written together or not at all.

    :meth:`reserve` gives a temporary file for each destination; :meth:`commit`
    moves them all into place (character devices and FIFOs first, written in
    place: they are never renamed over; then renames of regular files, which do
    not fail for lack of space); :meth:`discard` deletes them. Used as a context
    manager it commits on success and discards on any exception.
    """

    def __init__(self) -> None:
        self._pending: list[tuple[Path, Path]] = []

    def reserve(self, dest: str | Path) -> Path:
        """A new empty temporary file that will become ``dest``."""
        dest = _target(Path(dest))
        folder = Path(tempfile.gettempdir()) if is_stream(dest) else dest.parent
        try:
            fd, name = tempfile.mkstemp(prefix=f".{dest.name}.", suffix=dest.suffix, dir=folder)
        except OSError as exc:
            raise OutputError(f"{dest}: cannot create a file in {folder} ({_why(exc)})") from None
        os.close(fd)
        tmp = Path(name)
        _TEMPORARIES.add(tmp)
        self._pending.append((tmp, dest))
        return tmp

    def commit(self) -> None:
        """Move every reserved file into place, streams first (nothing after a stop)."""
        try:
            check_stop()
            streams = [(tmp, dest) for tmp, dest in self._pending if is_stream(dest)]
            files = [(tmp, dest) for tmp, dest in self._pending if not is_stream(dest)]
            for tmp, dest in streams:
                _copy_into(tmp, dest)
            for tmp, dest in files:
                _fsync(tmp, dest)
            for tmp, dest in files:
                _replace(tmp, dest)
        finally:
            self.discard()

    def discard(self) -> None:
        """Delete every temporary file still pending."""
        for tmp, _ in self._pending:
            _remove(tmp)
        self._pending.clear()

    def __enter__(self) -> "Transaction":
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is None:
            self.commit()
        else:
            self.discard()


@contextlib.contextmanager
def atomic_path(path: str | Path) -> Iterator[Path]:
    """Yield a temporary path that becomes ``path`` on success; deleted on any error.

    A regular file is replaced by a rename; a character device or FIFO is
    written in place; a failed write (e.g. no space left) raises
    :class:`OutputError`.
    """
    with Transaction() as out:
        tmp = out.reserve(path)
        try:
            yield tmp
        except OSError as exc:
            raise OutputError(f"{path}: cannot write ({_why(exc)})") from None


_TEMPORARIES: set[Path] = set()
_STOPPED: list[int] = []


class Interrupted(BaseException):
    """A signal (SIGINT, SIGTERM) stopped the run: its outputs are discarded.

    A BaseException, like KeyboardInterrupt, so that no ``except Exception`` keeps
    the run going. Libraries may re-raise it with another message (dm_control's
    MJCF parser does): :func:`stop_signal` tells which signal it was.
    """


def stop(signum: int) -> None:
    """Stop the run (from a signal handler): raise :class:`Interrupted` now, and again at
    the next commit in case the first one was swallowed (an exception raised inside a
    C callback, e.g. while numba compiles, is only reported, not propagated)."""
    _STOPPED.append(signum)
    raise Interrupted(signum)


def stop_signal() -> int | None:
    """The signal that asked the run to stop, if any."""
    return _STOPPED[0] if _STOPPED else None


def check_stop() -> None:
    """Raise :class:`Interrupted` if a stop was requested (for long loops to call)."""
    if _STOPPED:
        raise Interrupted(_STOPPED[0])


def clear_stop() -> None:
    """Forget a stop request (a new run, or Ctrl-C that only ended a prompt)."""
    _STOPPED.clear()


def remove_temporaries() -> None:
    """Delete every temporary output still on disk (after an interrupt or SIGTERM)."""
    for tmp in list(_TEMPORARIES):
        _remove(tmp)


def _remove(tmp: Path) -> None:
    _TEMPORARIES.discard(tmp)
    with contextlib.suppress(FileNotFoundError):
        os.unlink(tmp)


def _replace(tmp: Path, dest: Path) -> None:
    """Rename ``tmp`` over ``dest``, which must be absent or a regular file."""
    if dest.exists() and not dest.is_file():
        raise OutputError(f"{dest}: no longer a regular file; not replaced")
    os.chmod(tmp, 0o666 & ~_umask())  # mkstemp makes files private; outputs are not
    try:
        os.replace(tmp, dest)
    except OSError as exc:
        raise OutputError(f"{dest}: cannot write ({_why(exc)})") from None
    _TEMPORARIES.discard(tmp)


def _fsync(tmp: Path, dest: Path) -> None:
    """Flush ``tmp`` to disk: a rename must never publish a file the disk does not hold."""
    try:
        fd = os.open(tmp, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)
    except OSError as exc:
        raise OutputError(f"{dest}: cannot write ({_why(exc)})") from None


def _copy_into(tmp: Path, dest: Path) -> None:
    """Write ``tmp``'s bytes into the device or FIFO ``dest`` (opened without create or
    truncate; a FIFO blocks until a reader opens it)."""
    try:
        fd = os.open(dest, os.O_WRONLY)
        try:
            with open(tmp, "rb") as src:
                while chunk := src.read(1 << 20):
                    view = memoryview(chunk)
                    while view:
                        view = view[os.write(fd, view) :]
        finally:
            os.close(fd)
    except BrokenPipeError:
        raise  # the reader went away (e.g. `| head`): not a failed write
    except OSError as exc:
        raise OutputError(f"{dest}: cannot write ({_why(exc)})") from None


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _why(exc: OSError) -> str:
    return exc.strerror or str(exc)


def is_stream(path: str | Path) -> bool:
    """True for an existing character device or FIFO (written in place, never replaced)."""
    try:
        mode = os.stat(path).st_mode
    except OSError:
        return False
    return stat.S_ISCHR(mode) or stat.S_ISFIFO(mode)


def _target(path: Path) -> Path:
    """``path`` with symbolic links resolved: the file they name is the one replaced.
    A device or FIFO is kept as named (``/dev/stdout`` may resolve to a pipe with no path)."""
    return Path(os.path.realpath(path)) if path.is_symlink() and not is_stream(path) else path


def check_folder(folder: str | Path) -> None:
    """Fail unless files can be created in ``folder``: tried, not guessed from permissions
    (root passes every permission check, yet cannot create files in ``/proc``)."""
    folder = Path(folder)
    if not folder.is_dir():
        what = "is not a folder" if folder.exists() else "does not exist"
        raise OutputError(f"folder {folder} {what}")
    try:
        fd, probe = tempfile.mkstemp(prefix=".tissuesim-probe.", dir=folder)
    except OSError as exc:
        raise OutputError(f"cannot create files in folder {folder} ({_why(exc)})") from None
    os.close(fd)
    os.unlink(probe)


def check_output(path: str | Path, suffixes: tuple[str, ...] = ()) -> Path:
    """Fail before a long run if ``path`` cannot be written; return the file to write.

    Accepted: a new file in a folder where files can be created, a regular file
    there (replaced), a character device or FIFO (written in place, any name).
    Refused: an empty name, a folder, any other special file, a broken link,
    and, when ``suffixes`` is given, a file name with another suffix.
    """
    if str(path) == "":
        raise OutputError("an output file name must not be empty")
    given = Path(path)
    if given.is_symlink() and not given.exists():
        raise OutputError(f"{given}: broken symbolic link")
    dest = _target(given)
    if is_stream(dest):
        if not os.access(dest, os.W_OK):
            raise OutputError(f"{given}: not writable")
        return dest
    if dest.is_dir():
        raise OutputError(f"{given}: is a folder, not a file")
    if dest.exists() and not dest.is_file():
        raise OutputError(f"{given}: is a special file (not a regular file, device or FIFO)")
    if suffixes and dest.suffix.lower() not in suffixes:
        raise OutputError(f"{given}: the file name must end in {' or '.join(suffixes)}")
    if dest.exists() and not os.access(dest, os.W_OK):
        raise OutputError(f"{given}: is read-only")
    if not dest.parent.is_dir():
        raise OutputError(f"{given}: folder {dest.parent} does not exist")
    check_folder(dest.parent)
    return dest


def write_csv(path: str | Path, columns: dict[str, np.ndarray]) -> None:
    """Write equal-length columns (header = keys) atomically; 17 digits: floats round-trip."""
    names = list(columns)
    data = np.column_stack([np.asarray(columns[n], dtype=float) for n in names])
    with atomic_path(path) as tmp:
        np.savetxt(tmp, data, delimiter=",", header=",".join(names), comments="", fmt="%.17g")


def json_ready(obj):
    """``obj`` as strict JSON can hold it: numpy scalars and arrays as Python values,
    tuples as lists, and every non-finite float (NaN, inf) as None.

    JSON (RFC 8259) has no NaN or Infinity; Python's ``json`` writes them anyway, and
    strict parsers (JavaScript's ``JSON.parse``, Go, Rust's serde_json) reject the whole
    document. Where a value goes missing, the caller says why beside it.
    """
    if isinstance(obj, dict):
        return {str(k): json_ready(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [json_ready(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return json_ready(obj.tolist())
    if isinstance(obj, np.bool_):
        return bool(obj)
    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, float | np.floating):
        return float(obj) if math.isfinite(obj) else None
    return obj


def dumps_json(obj, indent: int | None = 2) -> str:
    """``obj`` as strict JSON text (:func:`json_ready`; ``allow_nan=False`` guards it)."""
    import json

    return json.dumps(json_ready(obj), indent=indent, allow_nan=False)


def write_json(path: str | Path, obj) -> None:
    """Write ``obj`` as indented JSON atomically, creating the folder (benchmark results)."""
    import json

    dest = Path(path)
    dest.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(dest) as tmp:
        tmp.write_text(json.dumps(obj, indent=2) + "\n")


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
