"""Output files, written together or not at all.

Every output is written to a temporary file beside its destination and renamed
into place, so an error never leaves a half-written file behind. Character
devices and FIFOs (``/dev/null``, a pipe) are written in place, never renamed
over; a failed write (no space left, ``/dev/full``) is an error. The temporaries
are registered with :mod:`tissuesim.stopping`, which deletes them when a signal
stops the run. Also here: the checks of output targets before a run, CSV and
strict-JSON writers, and :class:`WriterProcess`, a child process that writes outputs
(a plot, a recording) while its caller still runs.
"""

import contextlib
import importlib
import math
import os
import pickle
import stat
import subprocess
import sys
import tempfile
from collections.abc import Iterator
from pathlib import Path

import numpy as np

from tissuesim.errors import OutputError, TissueSimError
from tissuesim.stopping import add_temporary, check_stop, forget_temporary, remove_temporary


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
        add_temporary(tmp)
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
            remove_temporary(tmp)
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


def _replace(tmp: Path, dest: Path) -> None:
    """Rename ``tmp`` over ``dest``, which must be absent or a regular file."""
    if dest.exists() and not dest.is_file():
        raise OutputError(f"{dest}: no longer a regular file; not replaced")
    os.chmod(tmp, 0o666 & ~_umask())  # mkstemp makes files private; outputs are not
    try:
        os.replace(tmp, dest)
    except OSError as exc:
        raise OutputError(f"{dest}: cannot write ({_why(exc)})") from None
    forget_temporary(tmp)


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
    """Write equal-length columns (header = keys) atomically; 17 digits: floats round-trip.
    A column of strings (e.g. a row's kind) is written as it is: no comma or line break."""
    names = list(columns)
    arrays = [np.asarray(columns[n]) for n in names]
    text = [a.dtype.kind in "US" for a in arrays]
    fmt: str | list[str] = "%.17g"
    if any(text):
        for name, a, t in zip(names, arrays, text, strict=True):
            if t and any("," in v or "\n" in v for v in a.astype(str)):
                raise ValueError(f"CSV column {name!r}: a value holds a comma or line break")
        data = np.empty((len(arrays[0]), len(names)), dtype=object)  # floats stay floats
        for j, (a, t) in enumerate(zip(arrays, text, strict=True)):
            data[:, j] = a.astype(str) if t else a.astype(float)
        fmt = ["%s" if t else "%.17g" for t in text]
    else:
        data = np.column_stack([a.astype(float) for a in arrays])
    with atomic_path(path) as tmp:
        np.savetxt(tmp, data, delimiter=",", header=",".join(names), comments="", fmt=fmt)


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


class WriterProcess:
    """A child Python process that writes outputs for its caller, on another core.

    The child imports ``modules`` (and what they import, matplotlib or rerun: half a
    second each) while the caller works; each module's ``_writer()`` is a context manager
    giving the callable that takes the calls sent to that module. The caller
    :meth:`send` s them, pickled, in order; at :meth:`close` the child's input ends,
    every module's context closes and the child exits. It writes only files its caller
    reserved (:meth:`Transaction.reserve`), in place: killed at any moment, it leaves
    nothing the caller's transaction does not delete. It runs in its own session (a
    Ctrl-C in the terminal reaches the caller, which ends it) and ends when its input
    does, so it never outlives the command. See :func:`writer_process`.
    """

    def __init__(self, proc: subprocess.Popen, stderr):
        self._proc, self._stderr = proc, stderr

    @classmethod
    def start(cls, modules: tuple[str, ...]) -> "WriterProcess | None":
        """A child serving ``modules`` (None if no child can start: write here)."""
        if not sys.executable:
            return None
        # this tissuesim in the child, whatever the caller's sys.path; -P: no current
        # folder on its path (a local matplotlib.py must not shadow the library)
        root = str(Path(__file__).resolve().parents[1])
        path = os.pathsep.join(p for p in (root, os.environ.get("PYTHONPATH")) if p)
        try:
            stderr = tempfile.TemporaryFile()  # a file, not a pipe: the child never blocks on it
        except OSError:
            return None
        try:
            proc = subprocess.Popen(
                [sys.executable, "-P", "-c", _CHILD, *modules],
                stdin=subprocess.PIPE,
                stdout=subprocess.DEVNULL,
                stderr=stderr,
                env={**os.environ, "PYTHONPATH": path},
                start_new_session=True,
            )
        except OSError:
            stderr.close()
            return None
        return cls(proc, stderr)

    def send(self, module: str, name: str, *args, **kwargs) -> None:
        """Have the child's ``module`` writer take ``name(*args, **kwargs)`` (arguments
        pickled: numpy arrays as their bytes)."""
        try:
            call = (module, name, args, kwargs)
            pickle.dump(call, self._proc.stdin, protocol=pickle.HIGHEST_PROTOCOL)
            self._proc.stdin.flush()  # the child starts on it now
        except BrokenPipeError:  # the child ended early: close() says why
            pass

    def close(self, failed: bool = False) -> None:
        """End the child: killed when ``failed`` (the caller's run failed: what the child
        wrote goes with the caller's transaction), else its input closed and the child
        waited for. Its warnings go to stderr; a failure raises: exit status 2 is a
        :class:`~tissuesim.errors.TissueSimError`, an :class:`OutputError` with its one
        line; any other a RuntimeError with the child's traceback."""
        proc = self._proc
        if failed:
            proc.kill()
        with contextlib.suppress(BrokenPipeError):
            proc.stdin.close()
        try:
            code = proc.wait()
        except BaseException:  # a signal: the run is discarded, and the child with it first
            proc.kill()
            proc.wait()
            raise
        self._stderr.seek(0)
        err = self._stderr.read().decode(errors="replace")
        self._stderr.close()
        if failed:
            return
        if code == 2:
            lines = err.strip().splitlines()
            raise OutputError(lines[-1] if lines else "a writer process failed")
        if code != 0:
            raise RuntimeError(f"a writer process failed (exit status {code}):\n{err}")
        if err:
            sys.stderr.write(err)


@contextlib.contextmanager
def writer_process(*modules: str, enabled: bool = True) -> Iterator[WriterProcess | None]:
    """A :class:`WriterProcess` serving ``modules`` for the body (None without modules,
    when not ``enabled`` or when none could start: the caller writes in this process),
    closed when the body ends: waited for, or killed if the body raised. Leave it before
    committing the transaction its files belong to."""
    writer = WriterProcess.start(modules) if enabled and modules else None
    if writer is None:
        yield None
        return
    try:
        yield writer
    except BaseException:
        writer.close(failed=True)
        raise
    writer.close()


_CHILD = "from tissuesim.outputs import _serve_child; _serve_child()"


def _serve_child() -> None:
    """A :class:`WriterProcess` child: the writers of the modules named in ``sys.argv``
    take the calls read from stdin; exit status 2 and the message on stderr for a
    :class:`~tissuesim.errors.TissueSimError`."""
    import queue
    import threading

    # read as the caller sends, while a writer works: the caller never waits on a full pipe
    inbox: queue.SimpleQueue = queue.SimpleQueue()

    def read() -> None:
        try:
            while True:
                inbox.put(pickle.load(sys.stdin.buffer))
        except EOFError:
            pass
        finally:
            inbox.put(None)

    threading.Thread(target=read, daemon=True).start()
    status = 0
    try:
        with contextlib.ExitStack() as stack:
            writers = {
                m: stack.enter_context(importlib.import_module(m)._writer()) for m in sys.argv[1:]
            }
            while (call := inbox.get()) is not None:
                module, name, args, kwargs = call
                writers[module](name, *args, **kwargs)
    except TissueSimError as exc:
        print(exc, file=sys.stderr)
        status = 2
    # every file is closed (written, or refused and left to the caller to discard): skip the
    # interpreter's teardown, 0.3 s of CPU with matplotlib and rerun loaded that the caller
    # would wait for
    sys.stderr.flush()
    os._exit(status)
