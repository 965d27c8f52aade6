"""Outputs written together or not at all, the checks of output targets, and a stop
request discarding a run's outputs."""

import os
import stat

import numpy as np
import pytest

from tissuesim.errors import OutputError
from tissuesim.outputs import Transaction, check_output, is_stream, write_csv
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
