"""Stopping a run: the stop request a signal makes, and the temporary files to delete.

A signal handler (SIGINT, SIGTERM) calls :func:`stop`; long loops and every output
commit call :func:`check_stop`, so a stop that native code swallowed still ends the
run. Output temporaries (:class:`tissuesim.outputs.Transaction`) are registered here
so that :func:`remove_temporaries` can delete whatever a stopped run left behind.
This module imports nothing of tissuesim: the outputs depend on it, not vice versa.
"""

import contextlib
import os
from pathlib import Path

_STOPPED: list[int] = []
_TEMPORARIES: set[Path] = set()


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


def add_temporary(path: Path) -> None:
    """Register ``path``, a temporary file, for :func:`remove_temporaries` to delete."""
    _TEMPORARIES.add(path)


def forget_temporary(path: Path) -> None:
    """Unregister ``path``: it was moved into place, or is another process's to delete."""
    _TEMPORARIES.discard(path)


def remove_temporary(path: Path) -> None:
    """Delete the temporary file ``path`` (if still there) and unregister it."""
    _TEMPORARIES.discard(path)
    with contextlib.suppress(FileNotFoundError):
        os.unlink(path)


def remove_temporaries() -> None:
    """Delete every temporary output still on disk (after an interrupt or SIGTERM)."""
    for path in list(_TEMPORARIES):
        remove_temporary(path)
