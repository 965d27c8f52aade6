"""``tissuesim arm`` and ``tissuesim scene`` at the prompt (bad inputs: test_contract.py)."""

import json

import mujoco
import numpy as np
import pytest

from tissuesim import arm as arms
from tissuesim.cli import main


def test_fk_json_matches_the_library(capsys):
    assert (
        main(["arm", "fk", "--q", "0.1rad,-5deg,80mm,0deg,10deg,0rad", "--indenter", "flat"]) == 0
    )
    out = json.loads(capsys.readouterr().out)
    a = arms.load("psm", out["tcp_offset_m"])
    q = np.array([0.1, np.radians(-5), 0.08, 0.0, np.radians(10), 0.0])
    assert np.allclose(out["q"], q)
    assert np.allclose(out["p_tcp_base_m"], a.fk(q)[:3, 3], atol=1e-12)
    assert out["tcp_offset_m"] == pytest.approx(0.01)


def test_ik_json_reaches_the_target(capsys):
    assert main(["arm", "ik", "--tip", "10mm,-5mm,-90mm"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["error_m"] <= 1e-9
    assert np.allclose(out["p_tcp_base_m"], [0.01, -0.005, -0.09], atol=1e-9)


def test_scene_export_loads_in_mujoco(tmp_path, capsys):
    path = tmp_path / "scene.xml"
    argv = [
        "scene",
        "--export",
        str(path),
        "--arm",
        "ur5",
        "--indenter",
        "sphere",
        "--indenter-size",
        "4mm",
        "--patch",
        "30mm",
    ]
    assert main(argv) == 0
    model = mujoco.MjModel.from_xml_path(str(path))
    assert model.geom("ur5/indenter/face").size[0] == pytest.approx(0.004)
    assert model.geom("patch").size[:2] == pytest.approx([0.015, 0.015])
