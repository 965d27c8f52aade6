"""The membrane coupling (``--lateral``): its convergence and what it says about its patch."""

import math

import pytest

from tissuesim import library, protocols, scene
from tissuesim.indenters import Indenter
from tissuesim.palpation import Palpation, palpate
from tissuesim.rheology import KelvinVoigt
from tissuesim.tissue import GridSpec

LIVER = library.get("beef-liver-nonlinear-specific").specific_params()  # Table 4.6


def run(tissue, tension, n=16, side=0.02, fixed=False, depth=1e-3, rate=1e-3):
    grid = GridSpec(n, n, side / n, lateral=tension, fixed_edges=fixed)
    spec = scene.SceneSpec(arm="mocap", indenter=Indenter("sphere", 5e-3), grid=grid)
    return palpate(Palpation(spec, tissue, protocols.ramp_hold(depth, rate, 0.05, 1e-3)))


def test_a_membrane_that_carries_the_load_converges():
    """Soft liver, 20 N/m: the membrane carries most of the sphere's load, so a residual
    scaled by the element forces alone never settled ("did not converge")."""
    rec = run(LIVER, 20.0, n=32, depth=1e-3, rate=100e-3 / 60)  # failed before the fix
    assert rec["force_N"][-1] > 0


def test_the_membrane_says_when_its_dent_reaches_the_patch_edges():
    decay = math.sqrt(20.0 / LIVER.k0)  # 63 mm on a 20 mm patch
    notes = run(LIVER, 20.0).notes
    assert len(notes) == 1 and f"{decay * 1e3:.3g} mm" in notes[0] and "free edges" in notes[0]
    assert "fixed edges" in run(LIVER, 20.0, fixed=True).notes[0]
    stiff = KelvinVoigt(k=2e7, b=1e-6)  # sqrt(0.2 / 2e7) = 0.1 mm: the dent stays inside
    assert run(stiff, 0.2).notes == []


def test_the_membrane_force_depends_on_the_edges_only_when_the_note_says_so():
    """Where the note is silent (decay length 0.32 mm), free and fixed edges agree."""
    stiff = KelvinVoigt(k=2e6, b=1e-6)
    free, held = (run(stiff, 0.2, fixed=f)["force_N"][-1] for f in (False, True))
    assert held == pytest.approx(free, rel=1e-9)  # achieved


def test_the_membrane_edges_are_an_option_of_the_command(tmp_path, capsys):
    import json

    from tissuesim.cli import main

    argv = [
        "palpate",
        "--arm",
        "mocap",
        "--grid",
        "8",
        "--depth",
        "1mm",
        "--hold",
        "0.05s",
        "--indenter",
        "sphere",
        "--out",
        str(tmp_path / "p.csv"),
        "--no-plot",
        "--rerun",
        "off",
        "--json",
    ]
    assert main([*argv, "--lateral", "20N/m", "--edges", "fixed"]) == 0
    out = capsys.readouterr()
    summary = json.loads(out.out)
    assert summary["grid"]["edges"] == "fixed" and "fixed edges" in summary["warnings"][0]
    assert main([*argv, "--edges", "fixed"]) == 2
    assert "no effect on columns" in capsys.readouterr().err
