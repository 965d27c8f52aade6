"""Active palpation on the layer (``PressSetup.coupling == "layer"``): the coupling reaches
the press's scene, the layer's press stays within the strain the liver was measured to
and within the sensor, a saturated press is refused, and the layer's footprint (the
healthy press's own contact pressure) against the simulator's layer presses."""

import json
import math

import numpy as np
import pytest

from tissuesim.active import Presser, PressSetup, phantoms
from tissuesim.active.footprint import Footprint, node_forces
from tissuesim.active.press import LAYER_DEPTH, LAYER_SPHERE, PATCH_SIDE
from tissuesim.cli import main
from tissuesim.errors import ProtocolError, ValidityError
from tissuesim.indenters import Indenter
from tissuesim.scan import run_raster
from tissuesim.scan.sensor import IDEAL_SENSOR
from tissuesim.scene import SceneSpec
from tissuesim.tissue.grid import GridSpec
from tissuesim.tissue.maps import TissueMap

BASE = phantoms("uniform")[0].map.base
LAYER = PressSetup.benchmark("layer")
IDEAL = PressSetup(LAYER.grid, LAYER.sphere, LAYER.depth, sensor=IDEAL_SENSOR, coupling="layer")
"""The layer's press read by an ideal sensor, so that noise does not hide a bias."""


def test_the_coupling_reaches_the_press_scene():
    """The columns' press builds the scene it always built; the layer's a layer; an unknown
    coupling, or the membrane (no tension to give it), is refused in one error."""
    assert PressSetup().scene() == SceneSpec(
        arm="mocap",
        indenter=Indenter("sphere", 3e-3),
        grid=GridSpec(nx=32, ny=32, cell=PATCH_SIDE / 32),
    )
    assert PressSetup.benchmark() == PressSetup() and PressSetup().coupling == "columns"
    assert LAYER.scene().grid.coupling == "layer" and LAYER.scene().grid.nx == 64
    assert (LAYER.sphere, LAYER.depth) == (LAYER_SPHERE, LAYER_DEPTH)
    presser = Presser(TissueMap(BASE), PressSetup(grid=8, coupling="layer"), None)
    assert presser.scene.grid.coupling == "layer"
    for bad in ("membrane", "Layer", ""):
        with pytest.raises(ProtocolError, match="unknown coupling"):
            PressSetup(coupling=bad)


def test_the_layer_press_stays_within_the_measured_strain_and_reads_millinewtons():
    """The layer's press on the healthy liver: its largest local strain is within the 0.2
    (4 mm on 20 mm) the law was measured to (achieved 0.197), and it reads 7.3 mN
    (achieved 7.32 mN; the same press on the columns: 0.03 mN)."""
    job = Presser(TissueMap(BASE), IDEAL, np.random.default_rng(0)).job(0.1e-3, 0.07e-3)
    rec = run_raster(job).recording
    assert 0.18 < rec["max_strain"].max() <= 0.2
    assert node_forces(BASE, IDEAL, (0.1e-3, 0.07e-3)).sum() == pytest.approx(7.32e-3, rel=0.01)


def test_a_press_that_saturates_the_sensor_is_refused():
    """The columns' 3 mm sphere 3 mm deep on the layer drives the law to a strain of 0.96
    and the sensor to its 40 N capacity: the press is an error, not a clipped reading."""
    setup = PressSetup(grid=16, hold=0.02, coupling="layer")
    presser = Presser(TissueMap(BASE), setup, np.random.default_rng(0))
    with pytest.raises(ValidityError, match="saturated the force sensor at its 40 N"):
        presser.press(0.0, 0.0)


def test_the_layer_weighs_each_node_by_the_healthy_press_exactly():
    """The layer's operator is the homogeneous tissue's: a press on a map reads the
    healthy press's node forces weighting the nodes' stiffness ratios, to rounding
    (achieved 1e-15 of the contrast), for a disc of 8.2x as sharp as a node."""
    from tissuesim.tissue.regions import Disc

    disc = Disc(stiffness_scale=8.2, radius=1e-3, center=(0.11e-3, 0.0))
    at = (0.61e-3, 0.0)
    f = node_forces(BASE, IDEAL, at)
    model = f @ (7.2 * disc.weight(IDEAL.scene().grid.node_xy(), None)) / f.sum()
    rng = np.random.default_rng(0)
    measured = Presser(TissueMap(BASE, (disc,)), IDEAL, rng).press(*at).stiffness
    measured /= Presser(TissueMap(BASE), IDEAL, rng).press(*at).stiffness
    assert measured - 1 == pytest.approx(model, rel=1e-9)


def test_the_layer_footprint_predicts_the_layer_presses():
    """The footprint of the layer's press (16 healthy presses over a cell) against presses
    on single-d4-r8.2 (the 4 mm disc 8.2x stiffer, 0.5 mm transition) 0, 1 and 2 mm
    from its centre: within 0.5 % of the excess (achieved 0.17 %; 3.6 % on 32 x 32 nodes). The
    layer's press is narrower than the columns' (rms 0.62 mm per axis, columns 1.09)."""
    fp = Footprint.of(BASE, LAYER)
    assert Footprint.of(BASE, IDEAL) is fp  # the sensor does not change it
    assert fp.weights.sum() == pytest.approx(1.0)
    assert math.sqrt(fp.second_moment()) == pytest.approx(0.62e-3, abs=0.01e-3)
    ph = phantoms("single-d4-r8.2")[0]
    disc = ph.truth_regions()[0]
    centre = np.asarray(disc.center)
    rng = np.random.default_rng(0)
    on, off = Presser(ph.map, IDEAL, rng), Presser(TissueMap(BASE), IDEAL, rng)
    points = centre + np.array([[0.0, 0.0], [0.0, -1e-3], [0.0, -2e-3]])
    measured = [on.press(*p).stiffness / off.press(*p).stiffness - 1 for p in points]
    model = fp.contrast(points, lambda q: 7.2 * disc.weight(q, (PATCH_SIDE, PATCH_SIDE)))
    assert np.max(np.abs(np.array(measured) - model)) < 0.005 * 7.2, (measured, model)


def test_bench_palpation_takes_the_coupling(tmp_path, capsys, monkeypatch):
    """``--coupling layer`` runs the layer's press and records it in every row and in the
    table's metadata; an unknown coupling is one line of error and exit 2, no file."""
    import pyarrow.parquet as pq

    import tissuesim.active

    seen = []

    def fake_bench(names, chosen, seeds, setup, budget, progress):
        seen.append(setup)
        return [{"task_id": "t", "index": 0, "in.set": "none", "out.presses": 0, "host": "h"}]

    monkeypatch.setattr(tissuesim.active, "run_bench", fake_bench)
    out = tmp_path / "b.parquet"
    base = ["bench-palpation", "--phantoms", "uniform", "--seeds", "1", "--out", str(out)]
    assert main([*base, "--coupling", "nope"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--coupling" in err and "Traceback" not in err
    assert not out.exists() and not seen
    assert main([*base, "--coupling", "layer"]) == 0
    assert seen == [LAYER]
    table = pq.read_table(out)
    names = table.column_names
    assert names[names.index("in.set") + 1] == "in.coupling"  # beside the other inputs
    assert table.to_pylist()[0]["in.coupling"] == "layer"
    meta = json.loads(table.schema.metadata[b"tissuesim.sweep"])
    assert meta["coupling"] == "layer" and meta["press"]["sphere"] == LAYER_SPHERE
    assert main(base) == 0 and seen[-1] == PressSetup()
    assert pq.read_table(out).to_pylist()[0]["in.coupling"] == "columns"


def test_a_press_whose_axis_is_on_a_node_reads_as_its_mirror_image():
    """First touch on a single node: the contact solve's target there is 0 (its tolerance
    once collapsed to 1e-310 m and the conjugate gradients divided 0 by 0). The press on
    the node at (1.5, 0.5) cells reads what its mirror image at (-1.5, 0.5) reads."""
    c = PATCH_SIDE / IDEAL.grid
    presser = Presser(TissueMap(BASE), IDEAL, np.random.default_rng(0))
    on, mirror = presser.press(1.5 * c, 0.5 * c), presser.press(-1.5 * c, 0.5 * c)
    assert on.stiffness == pytest.approx(mirror.stiffness, rel=1e-9)  # achieved 1e-15
