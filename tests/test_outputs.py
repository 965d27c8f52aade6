"""Outputs written together or not at all, the checks of output targets, and a stop
request discarding a run's outputs."""

import os
import signal
import stat
import sys
import tempfile

import numpy as np
import pytest

from tissuesim.errors import OutputError
from tissuesim.outputs import (
    Transaction,
    WriterProcess,
    check_output,
    is_stream,
    write_csv,
    writer_process,
)
from tissuesim.stopping import Interrupted, clear_stop, remove_temporaries, stop, stop_signal


def test_a_transaction_writes_all_or_nothing(tmp_path):
    a, b = tmp_path / "a.csv", tmp_path / "b.csv"
    b.write_text("old\n")
    with pytest.raises(RuntimeError), Transaction() as tx:
        tx.reserve(a).write_text("new a\n")
        tx.reserve(b).write_text("new b\n")
        raise RuntimeError("the run failed")
    assert not a.exists() and b.read_text() == "old\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["b.csv"]  # no temporary left
    with Transaction() as tx:
        tx.reserve(a).write_text("new a\n")
        tx.reserve(b).write_text("new b\n")
    assert a.read_text() == "new a\n" and b.read_text() == "new b\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.csv", "b.csv"]


def test_a_stop_swallowed_by_native_code_still_discards_the_outputs(tmp_path):
    """A signal handler's exception raised inside a C callback is only reported; the
    stop is remembered and the commit refuses to publish anything."""
    out = tmp_path / "o.csv"
    try:
        with Transaction() as tx:
            tx.reserve(out).write_text("partial\n")
            try:
                stop(15)
            except Interrupted:
                pass  # what a C callback does with it
        raise AssertionError("the commit went ahead after a stop")
    except Interrupted:
        assert stop_signal() == 15
    finally:
        clear_stop()
    assert list(tmp_path.iterdir()) == []


def test_the_temporaries_of_a_stopped_run_are_deleted(tmp_path):
    """What a signal leaves behind (a reserved file, never committed) is deleted."""
    tx = Transaction()
    tx.reserve(tmp_path / "o.csv").write_text("partial\n")
    remove_temporaries()
    assert list(tmp_path.iterdir()) == []
    tx.discard()  # already deleted: nothing to do


@pytest.mark.parametrize(
    ("make", "message"),
    [
        (lambda p: p.mkdir(), "is a folder"),
        (lambda p: os.symlink(p.parent / "nowhere", p), "broken symbolic link"),
        (lambda p: None, None),  # a new file: fine
    ],
    ids=["folder", "broken-link", "new"],
)
def test_check_output(tmp_path, make, message):
    target = tmp_path / "x.csv"
    make(target)
    if message is None:
        assert check_output(target) == target
        assert list(tmp_path.iterdir()) == []  # the probe leaves nothing
    else:
        with pytest.raises(OutputError, match=message):
            check_output(target)


def test_write_csv_to_a_device_keeps_the_device(tmp_path):
    dev = tmp_path / "null"
    try:
        os.mknod(dev, stat.S_IFCHR | 0o666, os.makedev(1, 3))
    except PermissionError:
        pytest.skip("creating a character device needs CAP_MKNOD")
    assert check_output(dev) == dev and is_stream(dev)
    write_csv(dev, {"time_s": np.arange(3.0)})
    assert stat.S_ISCHR(dev.lstat().st_mode)


def test_a_link_to_a_fifo_is_written_through_the_link(tmp_path):
    """Like /dev/stdout -> /proc/self/fd/1 -> a pipe that has no path of its own."""
    fifo, link = tmp_path / "fifo", tmp_path / "link"
    os.mkfifo(fifo)
    os.symlink(fifo, link)
    assert check_output(link) == link and is_stream(link)


PROBE = """
import atexit, contextlib, sys, time
from tissuesim.errors import OutputError

atexit.register(lambda: print("teardown", file=sys.stderr))  # skipped: the child just ends

@contextlib.contextmanager
def _writer():
    def call(name, *args, **kwargs):
        if name == "append":
            with open(args[0], "a") as f:
                f.write(args[1] + kwargs.get("end", ""))
        elif name == "warn":
            print(args[0], file=sys.stderr)
        elif name == "refuse":
            raise OutputError(args[0])
        elif name == "sleep":
            time.sleep(args[0])
        else:
            raise KeyError(name)

    yield call
    print("closed", file=sys.stderr)
"""


@pytest.fixture
def probe(tmp_path, monkeypatch):
    """A module the writer child can serve (on its PYTHONPATH)."""
    (tmp_path / "writer_probe.py").write_text(PROBE)
    monkeypatch.setenv("PYTHONPATH", str(tmp_path))
    return "writer_probe"


def test_a_writer_process_runs_the_calls_in_order_and_ends(probe, tmp_path, capsys):
    out = tmp_path / "out.txt"
    with writer_process(probe) as writer:
        writer.send(probe, "append", str(out), "a")
        writer.send(probe, "warn", "a warning of the child")
        writer.send(probe, "append", str(out), np.arange(3).tobytes().hex(), end="\n")
    assert out.read_text() == "a" + np.arange(3).tobytes().hex() + "\n"
    assert writer._proc.returncode == 0
    # passed on, and the module's writer closed when the input ended
    assert capsys.readouterr().err == "a warning of the child\nclosed\n"


def test_a_writer_process_s_refusal_is_one_output_error(probe):
    writer = WriterProcess.start((probe,))
    writer.send(probe, "warn", "noise before")
    writer.send(probe, "refuse", "x.png: cannot write (No space left on device)")
    with pytest.raises(OutputError, match=r"^x.png: cannot write \(No space left on device\)$"):
        writer.close()


def test_a_writer_process_s_bug_is_raised_with_its_traceback(probe):
    writer = WriterProcess.start((probe,))
    writer.send(probe, "bogus")
    with pytest.raises(RuntimeError, match=r"(?s)exit status 1.*KeyError: 'bogus'"):
        writer.close()


def test_a_failed_run_kills_its_writer_process(probe):
    with pytest.raises(KeyError), writer_process(probe) as writer:
        raise KeyError("the run failed")
    assert writer._proc.returncode == -signal.SIGKILL  # not left to finish
    writer = WriterProcess.start((probe,))
    writer.send(probe, "refuse", "never reported")
    writer._proc.wait(timeout=60)  # the call reached it at once
    writer.close(failed=True)  # the run's own error is the one raised


def test_a_signal_while_waiting_for_the_writer_kills_it(probe, monkeypatch):
    """Ctrl-C while the caller waits: the child is ended before the caller discards the
    files it was writing."""
    writer = WriterProcess.start((probe,))
    writer.send(probe, "sleep", 60.0)
    wait = writer._proc.wait
    interrupted = []

    def interrupt_once(*args, **kwargs):
        if not interrupted:
            interrupted.append(True)
            raise KeyboardInterrupt
        return wait(*args, **kwargs)

    monkeypatch.setattr(writer._proc, "wait", interrupt_once)
    with pytest.raises(KeyboardInterrupt):
        writer.close()
    assert writer._proc.returncode == -signal.SIGKILL


def test_without_a_writer_process_the_caller_writes(monkeypatch, probe):
    with writer_process(probe, enabled=False) as writer:
        assert writer is None
    with writer_process() as writer:  # nothing to write
        assert writer is None
    with monkeypatch.context() as m:
        m.setattr(tempfile, "TemporaryFile", lambda: open("/nonexistent/x", "w+b"))
        assert WriterProcess.start((probe,)) is None
    monkeypatch.setattr(sys, "executable", "")
    with writer_process(probe) as writer:
        assert writer is None
