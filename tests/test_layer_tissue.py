"""The layer coupling in MuJoCo (``GridSpec(coupling="layer")``) against independent paths.

- the layer operator alone (no MuJoCo, no element kernel) for elastic contact;
- the correspondence principle for linear viscoelastic tissue: a flat punch's
  force is its elastic stiffness times the uniaxial stress history (computed
  by the lumped element), and a sphere's follows Lee and Radok's hereditary
  integral of Hertz's force (computed here by quadrature of the relaxation
  modulus);
- the arm and the kinematic indenter.
"""

import json
import math

import numpy as np
import pytest

from tissuesim import library, protocols, scene
from tissuesim.cli import main
from tissuesim.drivers.kinematic import KinematicDriver
from tissuesim.drivers.path import ContactPath
from tissuesim.errors import ModelValidityError, SceneError
from tissuesim.indenters import Indenter
from tissuesim.palpation import Palpation, palpate
from tissuesim.rheology import KelvinVoigt
from tissuesim.sensors import Sensor
from tissuesim.session import Session
from tissuesim.simulate import simulate
from tissuesim.tissue import GridSpec
from tissuesim.tissue.layer import Layer
from tissuesim.tissue.quasistatic import QuasiStaticTissue

H = 0.02  # [m] the specimens' height: strain = equivalent depth / H
SPRING = KelvinVoigt(k=5e5, b=1e-6)  # [N/m^3, N s/m^3]: E = k H = 10 kPa, damping negligible
E = SPRING.k * H
LINEAR = library.get("beef-liver-A").specific_params()  # a linear Wiechert, Table 4.3 per m^2


def run(indenter, history, tissue, n=16, side=0.02, arm="mocap", thickness=H, at=(0.0, 0.0), **kw):
    grid = GridSpec(n, n, side / n, thickness=thickness, coupling="layer", **kw)
    spec = scene.SceneSpec(arm=arm, indenter=indenter, grid=grid)
    return palpate(Palpation(spec, tissue, history, frames_every=50, at=at))


def _commit(x, active):
    """A linear spring pulls below zero strain."""
    pull = active & (x < 0)
    return pull if pull.any() else None


def elastic_force(layer, s):
    """Elastic contact by the operator alone: force [N] per unit modulus [m^2]."""
    lower, x = np.zeros(layer.n), np.zeros(layer.n)

    def free_depth(mask):
        lower[mask] = 0.0

    layer.contact(s, x, np.isfinite(s) & (s > 0), lower, free_depth, _commit)
    return float(x.sum()) / layer.height * layer.cell**2


def node_xy(n, side):
    return GridSpec(n, n, side / n).node_xy().T


def test_the_layer_in_mujoco_equals_the_operator_alone():
    n, side, R, d = 16, 0.02, 5e-3, 1e-3
    rec = run(Indenter("sphere", R), protocols.ramp_hold(d, 1e-3, 0.1, 1e-3), SPRING, n, side)
    X, Y = node_xy(n, side)
    rho2 = X * X + Y * Y
    s = np.where(rho2 < R * R, d - (R - np.sqrt(np.maximum(R * R - rho2, 0))), -np.inf)
    alone = E * elastic_force(Layer(n, n, side / n, H, 0.5, H), s)
    assert rec["force_N"][-1] == pytest.approx(alone, rel=1e-7)  # achieved 5.6e-11
    # the surface the recording shows beyond the contact is the layer's, not flat
    dent = rec.frames[-1]
    outside = rho2 > (1.5 * math.sqrt(R * d)) ** 2
    assert dent[outside].max() > 0.1 * d  # achieved 0.22 d: pulled down beside the sphere


def test_a_flat_punch_on_linear_viscoelastic_tissue_is_its_stiffness_times_the_stress():
    """Correspondence principle, constant contact: F(t) = S E-hereditary(d) = S H sigma(t),
    sigma the uniaxial stress of the same depth history (the lumped element per m^2)."""
    n, side, a = 16, 0.02, 0.01
    history = protocols.ramp_hold(1e-3, 100e-3 / 60, 1.0, 1e-3)
    rec = run(Indenter("flat", a), history, LINEAR, n, side)
    X, Y = node_xy(n, side)
    on = (np.abs(X) < a / 2) & (np.abs(Y) < a / 2)
    S = elastic_force(Layer(n, n, side / n, H, 0.5, H), np.where(on, 1.0, -np.inf))  # [m]
    sigma = simulate(LINEAR, protocols.from_samples(rec.t, rec["depth_m"])).force  # [Pa]
    touching = rec["depth_m"] > 1e-5
    ratio = rec["force_N"][touching] / (S * H * sigma[touching])
    assert np.abs(ratio - 1).max() < 1e-8  # achieved 1.1e-10


@pytest.mark.parametrize("rate", [0.5e-3, 5e-3])  # [m/s]: ramps of 2 s and 0.2 s
def test_a_sphere_on_linear_viscoelastic_tissue_follows_lee_and_radok(rate):
    """Lee and Radok (1960): with a growing contact, F(t) = 4 sqrt(R) / (3 (1 - nu^2))
    int E(t - s) d(delta^3/2)(s), E(t) = H (k0 + sum k_j exp(-t k_j / b_j)) the uniaxial
    relaxation modulus of the Wiechert element; a thick layer (a half-space)."""
    n, side, R, d = 24, 0.012, 4e-3, 0.5e-3
    history = protocols.ramp_hold(d, rate, 0.5, 1e-3)
    rec = run(Indenter("sphere", R), history, LINEAR, n, side, thickness=1.0)
    p = LINEAR
    t, delta = rec.t, np.maximum(rec["depth_m"], 0.0)

    def modulus(age):
        return H * (p.k0 + p.k1 * np.exp(-age * p.k1 / p.b1) + p.k2 * np.exp(-age * p.k2 / p.b2))

    increments = np.diff(delta**1.5, prepend=0.0)
    mid = t - np.diff(t, prepend=t[0]) / 2  # each increment at the middle of its step
    lee_radok = (
        np.array(
            [(modulus(tk - mid[: k + 1]) * increments[: k + 1]).sum() for k, tk in enumerate(t)]
        )
        * 4
        * math.sqrt(R)
        / (3 * 0.75)
    )
    peak = lee_radok.max()
    assert np.abs(rec["force_N"] - lee_radok).max() < 0.025 * peak  # achieved 1.5 %, 1.1 %


def test_the_identification_plate_on_a_layer_is_refused_and_would_be_a_punch_of_the_patch():
    """A plate larger than the patch: the layer continues beyond the patch unloaded, so
    the patch would be a square punch on it (stiffer than the columns' element x area,
    the cut specimen's uniaxial test). The scene refuses it, saying why."""
    n, side, d = 12, 0.02, 1e-3
    grid = GridSpec(n, n, side / n, coupling="layer")
    with pytest.raises(SceneError, match="must fit inside the patch"):
        scene.SceneSpec(arm="mocap", indenter=Indenter("flat", 0.03), grid=grid)
    square = E * elastic_force(Layer(n, n, side / n, H, 0.5, H), np.full(n * n, d))
    columns = SPRING.k * side * side * d
    assert square / columns > 2  # achieved 3.1: confined by the layer around it


def test_an_indenter_that_reaches_the_patch_edge_is_reported():
    R = 5e-3  # at 7 mm from the centre, 2 mm deep: its contact reaches past the 10 mm edge
    grid = GridSpec(16, 16, 0.02 / 16, coupling="layer")
    spec = scene.SceneSpec(arm="mocap", indenter=Indenter("sphere", R), grid=grid)
    history = protocols.ramp_hold(2e-3, 1e-3, 0.05, 1e-3)
    rec = palpate(Palpation(spec, SPRING, history, at=(7e-3, 0.0)))
    assert any("patch edge" in note for note in rec.notes)
    centred = palpate(Palpation(spec, SPRING, history))
    assert centred.notes == []


def test_the_arm_and_the_kinematic_indenter_agree_on_the_layer():
    history = protocols.ramp_hold(1e-3, 100e-3 / 60, 0.3, 1e-3)
    curves = [run(Indenter("sphere", 5e-3), history, LINEAR, arm=arm) for arm in ("mocap", "psm")]
    mocap, psm = (np.interp(curves[0].t, c.t, c["force_N"]) for c in curves)
    assert np.abs(psm - mocap).max() < 0.02 * mocap.max()  # achieved 0.9 %


def _palpate(tmp_path, *argv):
    return main(
        [
            "palpate",
            "--arm",
            "mocap",
            "--grid",
            "12",
            "--depth",
            "1mm",
            "--hold",
            "0.1s",
            "--out",
            str(tmp_path / "p.csv"),
            "--no-plot",
            "--rerun",
            "off",
            "--json",
            *argv,
        ]
    )


def test_cli_palpate_with_the_layer_reports_it(tmp_path, capsys):
    code = _palpate(
        tmp_path,
        "--coupling",
        "layer",
        "--indenter",
        "sphere",
        "--tissue",
        "beef-liver-A",
        "--thickness",
        "15mm",
        "--at",
        "1mm,-2mm",
    )
    assert code == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["grid"]["coupling"] == "layer"
    assert summary["grid"]["thickness_m"] == pytest.approx(0.015)
    assert summary["at_m"] == pytest.approx([1e-3, -2e-3])
    assert "max_strain" in (tmp_path / "p.csv").read_text().splitlines()[0]


@pytest.mark.parametrize(
    "argv, message",
    [
        (["--coupling", "layer", "--poisson", "0.7"], "poisson"),
        (["--poisson", "0.4"], "no effect on columns"),
        (["--coupling", "layer", "--lateral", "20N/m"], "no effect on layer"),
        (["--coupling", "membrane"], "needs --lateral"),
        (["--thickness", "10mm"], "needs --coupling layer"),
        (["--at", "30mm,0mm"], "off the 20 mm patch"),
        (["--at", "1mm"], "X,Y"),
        (["--coupling", "layer", "--indenter", "sphere", "--thickness", "2mm"], "two cells"),
        (["--coupling", "layer", "--indenter", "flat"], "must fit inside the patch"),
        (["--coupling", "layer", "--contact", "mujoco"], "needs the tissue's own contact"),
    ],
)
def test_bad_layer_options_are_one_line(argv, message, tmp_path, capsys):
    assert _palpate(tmp_path, *argv) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and len(err.splitlines()) == 1
    assert not (tmp_path / "p.csv").exists()


def test_a_tissue_map_on_the_layer_feels_its_inclusion():
    """Per-node laws on the layer (docs/layer.md: the operator stays the base tissue's):
    a sphere over the shipped metastasis (a 4 mm disc 8.2x stiffer) pushes back harder
    than over healthy liver, and the layer spreads the dent beyond the sphere either way."""
    from tissuesim.tissue import map_file

    tissue_map = map_file.load("liver-metastasis", lambda n: library.get(n).specific_params())
    grid = GridSpec(16, 16, 0.02 / 16, coupling="layer")
    spec = scene.SceneSpec(arm="mocap", indenter=Indenter("sphere", 3e-3), grid=grid)
    history = protocols.ramp_hold(0.5e-3, 1e-3, 0.05, 1e-3)
    over, beside = (
        palpate(Palpation(spec, tissue_map.network(grid), history, at=at, frames_every=50))
        for at in ((2.5e-3, -1.5e-3), (-5e-3, 5e-3))
    )
    assert over["force_N"][-1] > 2 * beside["force_N"][-1]  # achieved 23x (8.2x stiffer)
    for rec in (over, beside):
        assert (rec.frames[-1] > 0.02 * 0.5e-3).sum() > (rec.frames[-1] >= 0.45e-3).sum()


def test_a_released_layer_of_kelvin_voigt_tissue_creeps_back_by_backward_euler():
    """A parallel damper on the layer: once the ball has gone back to the surface, the
    nodes it no longer touches carry no force, so each equivalent depth obeys
    k x + b (x - x_old) / h = 0 every step: ``x_new = x_old b / (b + k h)`` (the element's
    backward-Euler creep), whatever the layer does with the surface."""
    k, b, h = 5e5, 5e4, 1e-3  # [N/m^3, N s/m^3, s]: a 0.1 s creep time
    t_knots, x_knots = [0.0, 0.2, 0.25, 0.4], [0.0, 1e-3, 0.0, 0.0]
    t = np.arange(0.0, 0.4 + 5e-4, h)
    history = protocols.from_samples(t, np.interp(t, t_knots, x_knots))
    grid = GridSpec(12, 12, 0.02 / 12, coupling="layer")
    spec = scene.SceneSpec(arm="mocap", indenter=Indenter("sphere", 5e-3), grid=grid)
    session = Session(spec, KelvinVoigt(k=k, b=b))
    depths, touched, forces = [], [], []

    class Watch(Sensor):
        columns = ()

        def read(self, session, out):
            depths.append(session.tissue.elements.x0.copy())
            touched.append(session.tissue.in_contact.copy())
            forces.append(session.tissue.elements.force.copy())

    path = ContactPath.press(history, spec.patch_center, 5e-4, h)
    session.run(KinematicDriver(path), sensors=[Watch()])
    x, free = np.array(depths[-100:]), np.array(touched[-100:]) == 0
    free = free[1:] & free[:-1]  # free over the step
    assert free.sum() > 0.9 * free.size and np.abs(x[0][free[0]]).max() > 1e-6
    peak = np.abs(np.array(forces)).max()
    assert np.abs(np.array(forces[-99:])[free]).max() <= 1e-9 * peak  # free: no force
    ratio = b / (b + k * h)
    assert np.allclose(x[1:][free], (x[:-1] * ratio)[free], rtol=1e-9, atol=1e-18)  # 8.9e-13


def test_an_overflowing_tissue_on_the_layer_fails_loudly():
    """A spring law far beyond its validity overflows at the first pressed step: the layer
    reports it as such (never a NaN force)."""
    absurd = library.get("beef-liver-nonlinear-specific").specific_params().replace(kappa0=1e6)
    grid = GridSpec(8, 8, 0.02 / 8, coupling="layer")
    spec = scene.SceneSpec(arm="mocap", indenter=Indenter("sphere", 5e-3), grid=grid)
    with pytest.raises(ModelValidityError, match="outside the model's validity"):
        palpate(Palpation(spec, absurd, protocols.ramp_hold(2e-3, 1e-2, 0.01, 1e-3)))


OFFSETS = [(0.05e-3, 0.0), (0.1e-3, 0.03e-3), (0.16e-3, 0.0), (0.3e-3, 0.2e-3), (0.3125e-3, 0.0)]


def test_a_small_punch_on_the_layer_presses_the_same_wherever_it_sits():
    """Sub-cell contact: a 2 mm punch on 0.625 mm cells (3.2 across) moved by fractions of a
    cell. The partly covered cells are compliances in series (docs/layer.md); with whole
    cells the same offsets changed the force by -15 % to -28 %."""
    spec = dict(n=32, side=0.02)
    history = protocols.ramp_hold(0.5e-3, 1e-3, 0.05, 1e-3)
    force = [
        run(Indenter("flat", 2e-3), history, SPRING, at=at, **spec)["force_N"][-1]
        for at in [(0.0, 0.0), *OFFSETS]
    ]
    change = np.array(force[1:]) / force[0] - 1
    assert abs(change[2]) < 0.005  # moved by 0.16 mm: achieved -0.37 % (the issue: 2 %)
    assert np.abs(change).max() < 0.02  # achieved 1.4 %


_MOVED = QuasiStaticTissue._moved


def _hold(monkeypatch, hold: float | None) -> None:
    """Covered fractions held by ``hold``, or (None) found afresh every step: the reference,
    whatever the skip's motion test says."""
    from tissuesim.tissue import quasistatic

    monkeypatch.setattr(quasistatic, "COVER_HOLD", 1e-12 if hold is None else hold)
    moved = (lambda self, d: math.inf) if hold is None else _MOVED
    monkeypatch.setattr(quasistatic.QuasiStaticTissue, "_moved", moved)


def _drive(hold, monkeypatch, lateral, seconds, x0=0.1e-3, angle=None):
    """A 2 mm punch pressed 0.5 mm deep into linear tissue in 0.1 s at ``x0`` [m] from the
    patch centre, then moved along x by ``lateral(t)`` [m] (and tilted by ``angle(t)``
    [rad], :class:`_Tilting`) for ``seconds`` [s], covered fractions held by ``hold``
    (:func:`_hold`): the contact force [N] every step and the tissue."""
    _hold(monkeypatch, hold)
    h, d = 1e-3, 0.5e-3
    grid = GridSpec(32, 32, 0.02 / 32, coupling="layer")
    spec = scene.SceneSpec(arm="mocap", indenter=Indenter("flat", 2e-3), grid=grid)
    t = np.arange(-0.1, 0.1 + seconds + h / 2, h)
    p = np.zeros((t.size, 3))
    p[:, 2] = -np.interp(t, [-0.1, 0.0, 0.1], [-0.5e-3, 0.0, d])
    p[:, 0] = x0 + np.where(t > 0.1, lateral(t - 0.1), 0.0)
    session = Session(spec, SPRING)
    forces = []

    class Watch(Sensor):
        columns = ()

        def read(self, session, out):
            forces.append(session.tissue.contact_force)

    path = ContactPath(t, p)
    driver = KinematicDriver(path) if angle is None else _Tilting(path, angle)
    session.run(driver, sensors=[Watch()])
    return np.array(forces), session.tissue


def _pressed_deeper_in_one_step(coupling, size, at, delta):
    """A flat punch of side ``size`` [m] at ``at`` [m] from the patch centre pressed 0.5 mm
    into linear tissue and held, its last step ``delta`` [m] deeper: per step, the contact
    force [N], the contact stiffness ``K[0, 0]`` [N/m] and how many cells it covers in
    part."""
    h, d = 1e-3, 0.5e-3
    grid = GridSpec(32, 32, 0.02 / 32, coupling=coupling)
    spec = scene.SceneSpec(arm="mocap", indenter=Indenter("flat", size), grid=grid)
    t = np.arange(-0.1, 0.15 + h / 2, h)
    p = np.zeros((t.size, 3))
    p[:, 0], p[:, 1] = at
    p[:, 2] = -np.interp(t, [-0.1, 0.0, 0.1], [-0.5e-3, 0.0, d])
    p[-1, 2] -= delta
    session = Session(spec, LINEAR)
    rows = []

    class Watch(Sensor):
        columns = ()

        def read(self, session, out):
            tissue = session.tissue
            part = ((tissue._cover > 0.0) & (tissue._cover < 1.0)).sum()
            rows.append((tissue.contact_force, tissue._K[0, 0], part))

    session.run(KinematicDriver(ContactPath(t, p)), sensors=[Watch()])
    return np.array(rows)


@pytest.mark.parametrize("coupling", ["layer", "columns"])
@pytest.mark.parametrize(("size", "at"), [(2.5e-3, (0.0, 0.0)), (2e-3, (0.1e-3, 0.17e-3))])
def test_the_contact_stiffness_is_the_force_derivative_with_partly_covered_cells(
    coupling, size, at
):
    """The stiffness the tissue gives the arm's implicit step (``K[0, 0]``, dFz/dz) is
    the derivative of the contact force with respect to the punch's depth, with the
    punch on whole cells and with cells covered in part, on the layer and on the
    columns: one step pressed 10 nm deeper than a held punch changes the force by ``K``
    times 10 nm on linear viscoelastic tissue (achieved 1e-11 relative in all four; as
    it was, the partly covered footprint's was 32 % too low on the layer, the covered
    fraction counted twice, and 56 % too high on the columns, not counted)."""
    held, deeper = (_pressed_deeper_in_one_step(coupling, size, at, delta) for delta in (0, 1e-8))
    assert (held[-1, 2] > 0) == (at != (0.0, 0.0))  # cells covered in part: off the grid
    slope = (deeper[-1, 0] - held[-1, 0]) / 1e-8
    assert held[-2, 1] == pytest.approx(slope, rel=1e-6)


def test_the_held_covered_fractions_follow_the_exact_ones_under_a_sliding_punch(monkeypatch):
    """The layer keeps each covered fraction until it changes by 1/256 and does not look
    again while the indenter has moved by less than a quarter of that (an arm's jitter
    would otherwise cost a contact solve every step). Against fractions found afresh every
    step, the force of a punch slid across a cell stays within a fraction of a percent and
    moves in steps of a fraction of a percent (whole cells: 15 %): at 1.6 um a step (the
    coverage is found every step) and at 0.2 um a step (found every third step, the edges
    crossing a row of centres in between)."""
    cell = 0.02 / 32
    # a cell in 0.4 s; 0.16 mm in 0.8 s from where both edges cross a row of centres
    for seconds, span, x0 in ((0.4, cell, 0.1e-3), (0.8, 0.16e-3, -0.0825e-3)):
        slide = lambda t, span=span, seconds=seconds: span * t / seconds  # noqa: E731
        exact, _ = _drive(None, monkeypatch, slide, seconds, x0)
        held, tissue = _drive(1.0 / 256, monkeypatch, slide, seconds, x0)
        sliding = slice(len(exact) - int(seconds * 1e3), None)
        peak = exact.max()
        assert np.abs(held - exact).max() < 0.003 * peak  # achieved 0.066 %, 0.080 %
        assert np.abs(np.diff(held[sliding])).max() < 0.003 * peak  # achieved 0.095 %, 0.11 %
        assert np.ptp(exact[sliding]) > 5e-4 * peak  # the force does change: 0.95 %, 0.11 %


def test_the_layer_starts_each_step_from_the_last_one():
    """A sphere pressed at 5 mm/s: each step's contact solve starts from the last step's
    equivalent depths carried on at their rate, so that it costs about one
    conjugate-gradient iteration a step (1073 iterations, 1.8 a step, from the last
    depths without their rate, or from zero)."""
    grid = GridSpec(16, 16, 0.02 / 16, coupling="layer")
    spec = scene.SceneSpec(arm="mocap", indenter=Indenter("sphere", 5e-3), grid=grid)
    session = Session(spec, LINEAR)
    history = protocols.ramp_hold(2e-3, 5e-3, 0.1, 1e-3)
    path = ContactPath.press(history, spec.patch_center, 5e-4, 1e-3)
    session.run(KinematicDriver(path))
    assert session.tissue.layer.iterations < 1.3 * len(path.t)  # achieved 617 in 601 steps


def test_a_jittering_punch_costs_the_layer_no_coverage_and_no_solve(monkeypatch):
    """An arm's sub-micrometre jitter (here 0.2 um along x at 50 Hz) about a held punch:
    the outline's coverage is not looked at again and the contact set moves by its
    rigid-motion responses without a solve, where fractions found afresh every step
    would cost both every step; the force is the same. With 3 urad of tilt at 37 Hz as
    well, the coverage is still not looked at again (the targets of the outline's cells
    then change by more than a rigid motion, and the set is solved)."""
    jitter = lambda t: 0.2e-6 * np.sin(2 * np.pi * 50 * t)  # noqa: E731
    wobble = lambda t: 3e-6 * math.sin(2 * np.pi * 37 * t)  # noqa: E731
    for angle in (None, wobble):
        runs = {}
        for hold in (None, 1.0 / 256):
            forces, tissue = _drive(hold, monkeypatch, jitter, 0.0, angle=angle)
            outline, solves = tissue.outline_updates, tissue.layer.solves
            forces, tissue = _drive(hold, monkeypatch, jitter, 0.3, angle=angle)
            runs[hold] = (forces, tissue.outline_updates - outline, tissue.layer.solves - solves)
        (exact, exact_outline, exact_solves), (held, outline, solves) = runs.values()
        assert exact_outline == 300 and outline == 0  # achieved 300 and 0, both cases
        assert np.abs(held - exact).max() < 1e-3 * exact.max()  # achieved 1.2e-4 both
        if angle is None:
            assert exact_solves > 250 and solves <= 2  # achieved 271 and 1 (a refresh)


class _Tilting(KinematicDriver):
    """The mocap punch on its path, tilted about world y through its face's centre (which
    then does not move) by ``angle(t)`` [rad]."""

    def __init__(self, path, angle):
        super().__init__(path)
        self.angle = angle

    def start(self, session) -> None:
        face = session.model.geom(session.scene.face_geom)
        self._centre = float(session.model.geom_size[face.id][2])  # above the contact point
        self._quat = session.data.mocap_quat[0]
        self._q0 = self._quat.copy()
        super().start(session)

    def command(self, session, k: int) -> None:
        a = self.angle(self.t[k])
        c, s = math.cos(a / 2), math.sin(a / 2)
        w0, x0, y0, z0 = self._q0  # (cos, 0, sin, 0) about y, times the rest pose
        self._quat[:] = (c * w0 - s * y0, c * x0 + s * z0, c * y0 + s * w0, c * z0 - s * x0)
        up, mocap = self.actuator.offset - self._centre, self.actuator.mocap
        p = self.path.p_world[k]
        mocap[:] = (p[0] + up * math.sin(a), p[1], p[2] + self._centre + up * math.cos(a))


def test_a_tilting_punch_has_its_coverage_found_again(monkeypatch):
    """A punch tilted by 3 deg about its face's centre (no point of it translates there):
    the held fractions follow the rotation too (a skip that looked only at the face's
    position kept them and missed the exact ones by 0.21 % of peak)."""
    h, d, seconds = 1e-3, 0.5e-3, 0.3
    t = np.arange(-0.1, 0.1 + seconds + h / 2, h)
    p = np.zeros((t.size, 3))
    p[:, 0], p[:, 2] = 0.1e-3, -np.interp(t, [-0.1, 0.0, 0.1], [-0.5e-3, 0.0, d])
    grid = GridSpec(32, 32, 0.02 / 32, coupling="layer")
    spec = scene.SceneSpec(arm="mocap", indenter=Indenter("flat", 2e-3), grid=grid)
    runs = {}

    class Watch(Sensor):
        columns = ()

        def read(self, session, out):
            runs[hold].append(session.tissue.contact_force)

    def angle(s):
        return math.radians(3) * min(max(s - 0.1, 0.0) / seconds, 1.0)

    for hold in (None, 1.0 / 256):
        _hold(monkeypatch, hold)
        runs[hold] = []
        Session(spec, SPRING).run(_Tilting(ContactPath(t, p), angle), sensors=[Watch()])
    exact, held = (np.array(f) for f in runs.values())
    assert np.ptp(exact[-300:]) > 2e-3 * exact.max()  # the tilt changes the force: 0.38 %
    assert np.abs(held - exact).max() < 1.5e-3 * exact.max()  # achieved 0.076 %
