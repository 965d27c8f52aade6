"""Figures drawn by a writer process (tissuesim.plotting.draw): the same PNG as drawn here,
its errors reported as the caller's; the main job's command draws and records in one."""

import json
import subprocess
import sys

import numpy as np
import pytest

from tissuesim.errors import OutputError
from tissuesim.outputs import writer_process
from tissuesim.plotting import draw, plot_force_curves


def _curves():
    t = np.linspace(0.0, 3.0, 3001)
    x = np.minimum(t, 2.4) * 100e-3 / 60
    f = np.where(t < 2.4, (x / 4e-3) ** 4, 0.5 + 0.5 * np.exp(2.4 - t))
    return t, x, {"tissue reaction": f, "contact": 0.9 * f}


def test_the_writer_draws_the_figure_drawn_here(tmp_path):
    t, x, curves = _curves()
    plot_force_curves(tmp_path / "here.png", t, x, curves, title="a title")
    there = tmp_path / "there.png"
    there.touch()  # the caller's reserved file: written in place, not replaced
    inode = there.stat().st_ino
    with writer_process("tissuesim.plotting") as writer:
        draw(writer, plot_force_curves, there, t, x, curves, title="a title")
    assert writer._proc.returncode == 0  # waited for
    assert there.read_bytes() == (tmp_path / "here.png").read_bytes()
    assert there.stat().st_ino == inode
    assert sorted(p.name for p in tmp_path.iterdir()) == ["here.png", "there.png"]


def test_without_a_writer_the_figure_is_drawn_here(tmp_path):
    t, x, curves = _curves()
    draw(None, plot_force_curves, tmp_path / "p.png", t, x, curves)
    assert (tmp_path / "p.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_the_writer_s_write_error_is_the_caller_s_one_line(tmp_path):
    t, x, curves = _curves()
    missing = tmp_path / "gone" / "p.png"
    with pytest.raises(OutputError, match=r"gone/p.png: cannot write \(No such file"):
        with writer_process("tissuesim.plotting") as writer:
            draw(writer, plot_force_curves, missing, t, x, curves)
    assert list(tmp_path.iterdir()) == []


def test_only_this_module_s_figures_are_drawn(tmp_path):
    with pytest.raises(ValueError, match="plot_"):
        draw(None, print, tmp_path / "p.png")
    assert list(tmp_path.iterdir()) == []


def test_the_palpate_command_draws_and_records_in_children(tmp_path):
    """Neither matplotlib nor rerun is imported by the command's own process; the plot and
    the recording are written."""
    code = (
        "import json, sys; from tissuesim.cli import main; "
        "code = main(['palpate', '--arm', 'mocap', '--grid', '2', '--hold', '0.1s', '--json']); "
        "print(json.dumps([code, 'matplotlib' in sys.modules, 'rerun' in sys.modules]), "
        "file=sys.stderr)"
    )
    proc = subprocess.run(
        [sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True, timeout=300
    )
    assert json.loads(proc.stderr.strip().splitlines()[-1]) == [0, False, False], proc.stderr
    out = tmp_path / "tissuesim-out"
    assert (out / "palpate.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert (out / "palpate.rrd").stat().st_size > 0
    assert sorted(p.name for p in out.iterdir()) == ["palpate.csv", "palpate.png", "palpate.rrd"]
