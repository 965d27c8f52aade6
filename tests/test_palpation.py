"""Palpation of the distributed tissue in MuJoCo against independent paths, and the CLI."""

import json
from pathlib import Path

import mujoco
import numpy as np
import pytest

from tissuesim import library, prescribed_shape, protocols, scene
from tissuesim.cli import main
from tissuesim.curves import read_curve, read_si_curve
from tissuesim.drivers.kinematic import KinematicDriver
from tissuesim.drivers.path import ContactPath
from tissuesim.errors import ModelValidityError, SimulationError
from tissuesim.indenters import Indenter
from tissuesim.palpation import Palpation, palpate
from tissuesim.rheology import Elements, KelvinVoigt
from tissuesim.session import Session
from tissuesim.simulate import simulate
from tissuesim.tissue import GridSpec

LIVER = library.get("beef-liver-nonlinear-specific").specific_params()  # Table 4.6
ECOFLEX = Path(__file__).parent / "data" / "ecoflex-compression-ramp" / "EF30_0T_A1.csv"
RAMP_HOLD = protocols.ramp_hold(4e-3, 100e-3 / 60, 0.6, 1e-3)  # 2.4 s ramp, 0.6 s hold
FAST = protocols.ramp_hold(4e-3, 750e-3 / 60, 0.5, 1e-3)  # 0.32 s ramp: 137 N/s at the corner
FLAT = Indenter("flat", 0.03)  # larger than the 20 mm patch
SPHERE = Indenter("sphere", 0.005)
WEDGE = Indenter("wedge", 0.03)
AREA = 0.02 * 0.02


def run(
    arm="mocap",
    n=6,
    indenter=FLAT,
    history=RAMP_HOLD,
    tissue=LIVER,
    contact="tissue",
    frames_every=100,
    **grid_kw,
):
    grid = GridSpec(n, grid_kw.pop("ny", n), grid_kw.pop("cell", 0.02 / n), **grid_kw)
    spec = scene.SceneSpec(arm=arm, indenter=indenter, grid=grid, contact=contact)
    return palpate(Palpation(spec, tissue, history, frames_every=frames_every))


@pytest.fixture(scope="module")
def mocap_flat():
    return run("mocap", 8)


@pytest.fixture(scope="module")
def psm_flat():
    return run("psm", 8)


@pytest.fixture(scope="module")
def mocap_mujoco():
    return run("mocap", 8, contact="mujoco")


def hold(rec, ramp=2.4):
    return rec.t >= ramp + 0.1


def single_element(history):
    single = simulate(LIVER.scaled(AREA), history)
    return single.force


@pytest.mark.parametrize("history", [FAST, "ecoflex"], ids=["750mm/min", "ecoflex-history"])
def test_tissue_contact_equals_the_single_element_times_area_at_every_sample(history):
    """A punch larger than the patch presses every node to its own depth: the reaction
    is the element x area (Eq. 4.17) at every sample, ramp included: no lag, no
    sinking. The measured Ecoflex compression history (10 Hz, scaled to 4 mm) is
    followed at the 1 ms physics step; the reference element is stepped on the same
    samples. The issue asks for 1e-3 of peak; achieved 1.7e-15 (750 mm/min) and
    1.2e-12 (the measured history)."""
    if history == "ecoflex":
        curve = read_curve(ECOFLEX)
        history = protocols.from_samples(curve.t - curve.t[0], np.maximum(curve.x, 0.0) * 0.2)
    rec = run("mocap", 4, history=history, frames_every=0)
    commanded = protocols.from_samples(rec.t, rec["depth_cmd_m"])
    assert np.abs(rec["depth_cmd_m"] - np.interp(rec.t, history.t, history.x)).max() <= 1e-18
    expected = single_element(commanded)
    err = np.abs(rec["force_N"] - expected).max() / expected.max()
    assert err <= 1e-11


def test_psm_reaction_equals_the_element_under_its_own_depth(psm_flat):
    """With the arm the depth is wherever the servos put the punch: the reaction equals
    the single element driven by that recorded depth (achieved 1.6e-14 of peak)."""
    rec = psm_flat
    history = protocols.from_samples(rec.t, np.maximum(rec["depth_m"], 0.0))
    expected = simulate(LIVER.scaled(AREA), history).force
    # the recording starts at the surface (a jump of < 1 um): compare after 10 ms
    on = rec.t > 0.01
    assert np.abs(rec["force_N"] - expected)[on].max() <= 1e-12 * expected.max()


@pytest.mark.parametrize("which", ["mocap_flat", "psm_flat", "mocap_mujoco"])
def test_three_read_outs_agree_at_steady_hold(which, request):
    """Reaction, contact and the arm's F/T sensor: one force at rest (achieved 1.8e-15
    relative for mocap; for the PSM 7e-16 between reaction and contact and 1.7e-5 for
    its F/T sensor, which also feels the arm settling 0.1 s after the ramp, falling to
    2e-8; with MuJoCo's contact, whose contact force is read from MuJoCo's contacts on
    the indenter face, 1.3e-8)."""
    rec = request.getfixturevalue(which)
    on = hold(rec)
    bound = {"mocap_flat": 1e-12, "psm_flat": 1e-4, "mocap_mujoco": 1e-7}[which]
    for other in ("contact_force_N", "arm_force_N"):
        assert np.max(np.abs(rec[other][on] / rec["force_N"][on] - 1)) <= bound


def test_arm_and_mocap_give_the_same_force_curve(mocap_flat, psm_flat):
    """The PSM's tracking error is the only difference (achieved: RMS 0.10 %, peak 0.58 %)."""
    peak = mocap_flat["force_N"].max()
    diff = psm_flat["force_N"] - np.interp(psm_flat.t, mocap_flat.t, mocap_flat["force_N"])
    assert np.sqrt(np.mean(diff**2)) <= 0.005 * peak
    assert abs(psm_flat["force_N"].max() / peak - 1) <= 0.01


def wedge_strip(cell=1e-4, contact="tissue", lateral=0.0, history=RAMP_HOLD):
    """The wedge across a strip of 4 nodes along its edge (uniform along it, as the thesis
    assumes), 6 mm wide."""
    ny = int(round(0.006 / cell))
    rec = run("mocap", 4, WEDGE, history, ny=ny, cell=cell, contact=contact, lateral=lateral)
    return rec, ny


def test_wedge_equals_the_prescribed_shape_reference_at_every_sample():
    """Without lateral coupling each node goes exactly as deep as the wedge pushes it:
    the thesis's Eq. 4.17 over the wedge's own profile (point nodes), computed without
    MuJoCo (tissuesim.prescribed_shape). Achieved 7.3e-7 of peak: MuJoCo stores the
    wedge mesh in float32 (0.5 nm)."""
    cell = 2e-4
    rec, ny = wedge_strip(cell)
    ref, _ = prescribed_shape.line_force(
        LIVER, RAMP_HOLD, prescribed_shape.wedge_profile(np.radians(30)), cell, ny, 4 * cell
    )
    ref = np.interp(rec.t, RAMP_HOLD.t, ref)
    assert np.abs(rec["force_N"] - ref).max() <= 1e-5 * ref.max()


def test_grid_convergence_of_the_wedge():
    """The wedge force per unit length at 4 mm converges at second order in the cell (the
    nodes sample the profile as a midpoint rule): each halving from 0.2 mm changes it
    about 4x less than the last (achieved 4.1 %, then 1.0 %: ratio 4.07)."""
    per_length = []
    for cell in (2e-4, 1e-4, 5e-5):
        rec, _ = wedge_strip(cell, history=protocols.ramp(4e-3, 100e-3 / 60, 1e-3))
        per_length.append(rec["force_N"][-1] / (4 * cell))
    first, second = (abs(b / a - 1) for a, b in zip(per_length, per_length[1:], strict=False))
    assert 3.5 <= first / second <= 4.5 and second <= 0.015


@pytest.mark.parametrize("lateral", [0.0, 0.5], ids=["uncoupled", "membrane"])
@pytest.mark.parametrize("kind", ["flat", "wedge", "sphere"])
def test_tissue_contact_agrees_with_mujoco_contact(kind, lateral):
    """The two independent contact paths, same job: within 1 % of peak at hold (the
    MuJoCo path's undamped membrane rings about its equilibrium: hold means there).
    Achieved, uncoupled (largest) / coupled (mean): flat 5.9e-4 / 5.3e-4, wedge 0.86 % /
    0.20 %, sphere 0.80 % / 0.52 %; the MuJoCo nodes' contact spheres and soft contact
    make the difference."""
    if kind == "wedge":
        (a, _), (b, _) = (wedge_strip(1e-4, c, lateral) for c in ("tissue", "mujoco"))
    else:
        ind = FLAT if kind == "flat" else SPHERE
        a, b = (run("mocap", 16, ind, contact=c, lateral=lateral) for c in ("tissue", "mujoco"))
    peak = a["force_N"].max()
    on = hold(a)
    fa, fb = a["force_N"][on], np.interp(a.t, b.t, b["force_N"])[on]
    if lateral:
        assert abs(fa.mean() - fb.mean()) <= 0.01 * peak
    else:
        assert np.abs(fa - fb).max() <= 0.01 * peak


def test_membrane_edge_profile_is_the_closed_form():
    """A long flat punch held on a coupled linear foundation (specific stiffness k',
    tension T): beyond its edge the surface decays as exp(-y / l), l = sqrt(T / k'). On
    the grid (cell c) the exact solution at the j-th of the N free rows is
    ``delta (r^(j+1) + r^(2N+1) r^-(j+1)) / (1 + r^(2N+1))``, ``r + 1/r - 2 = k' c^2 / T``
    (the second term: the free far edge; achieved 5.7e-9 relative); its decay length
    ``-c / ln r`` is l to the discretisation's c^2 / (24 l^2) (2.0013 mm for 2 mm)."""
    k_spec, T, cell, depth = 5000.0, 0.02, 2.5e-4, 1e-3
    tissue = KelvinVoigt(k=k_spec, b=1.0)  # elastic once the punch holds still
    grid = GridSpec(4, 120, cell, lateral=T)
    h = protocols.ramp_hold(depth, 10e-3, 0.05, 1e-3)
    spec = scene.SceneSpec(arm="mocap", indenter=FLAT, grid=grid)
    rec = palpate(Palpation(spec, tissue, h, frames_every=10, at=(0.0, -0.015)))
    x = rec.frames[-1].reshape(120, 4)
    assert np.ptp(x, axis=1).max() <= 1e-15  # uniform along the punch's edge
    y = grid.node_xy().reshape(120, 4, 2)[:, 0, 1]
    free = x[y > 0, 0]
    a = k_spec * cell**2 / T
    r = 1 + a / 2 - np.sqrt(a + a * a / 4)
    N = free.size
    j = np.arange(N)
    exact = depth * (r ** (j + 1) + r ** (2 * N + 1) * r ** -(j + 1)) / (1 + r ** (2 * N + 1))
    assert free == pytest.approx(exact, rel=1e-7)
    ell = np.sqrt(T / k_spec)
    assert -cell / np.log(r) == pytest.approx(ell, rel=(cell / ell) ** 2 / 12)
    assert np.all(x[y < 0] == pytest.approx(depth, rel=1e-12))  # pressed under the punch


def test_the_viewer_height_field_follows_the_surface():
    """The quasi-static tissue's visual height field (MuJoCo's viewer, scene export) shows the
    last frame's node depths: elevation 1 - depth / thickness, node for node (float32)."""
    grid = GridSpec(8, 8, 0.02 / 8)
    session = Session(scene.SceneSpec(arm="mocap", indenter=FLAT, grid=grid), LIVER)
    h = protocols.ramp_hold(2e-3, 750e-3 / 60, 0.05, 1e-3)
    path = ContactPath.press(h, (0.0, 0.0), 5e-4, session.timestep)
    rec = session.run(KinematicDriver(path), frames_every=10)
    m = session.model
    hid = m.hfield("tissue/surface").id
    data = m.hfield_data[m.hfield_adr[hid] : m.hfield_adr[hid] + grid.n]
    assert np.allclose(data, 1.0 - rec.frames[-1] / grid.thickness, rtol=0, atol=1e-7)
    assert data.min() < 0.95  # dented 2 mm of 20
    # it spans the node grid (half-sizes), its top at the undeformed surface
    half = (grid.nx - 1) * grid.cell / 2, (grid.ny - 1) * grid.cell / 2
    assert np.allclose(m.hfield_size[hid, :3], [*half, grid.thickness], rtol=1e-15)
    geom = m.geom("tissue/surface")
    assert np.allclose(geom.pos, [0.0, 0.0, -grid.thickness], rtol=1e-15)


def test_lateral_coupling_widens_the_dent_and_stiffens():
    (plain, ny), (coupled, _) = wedge_strip(2e-4), wedge_strip(2e-4, lateral=0.5)
    width = [np.sum(r.frames[-1].reshape(ny, 4)[:, 1] > 0.01 * 4e-3) for r in (plain, coupled)]
    assert width[1] > 2 * width[0]
    assert coupled["force_N"].max() > 1.5 * plain["force_N"].max()
    on = hold(coupled)  # quasi-static: no ringing, the read-outs are one force
    # achieved 3.9e-12 (the membrane's equilibrium residual)
    assert np.abs(coupled["contact_force_N"][on] / coupled["force_N"][on] - 1).max() <= 1e-10


def test_long_hold_relaxes_monotonically_to_the_model():
    """60 s at 1 kHz: finite, monotone, and the single element's relaxation (achieved 3.4e-14)."""
    h = protocols.ramp_hold(4e-3, 750e-3 / 60, 60.0, 1e-3)
    rec = run("mocap", 2, history=h, frames_every=0)
    on = rec.t >= 0.32 + 0.1
    f = rec["force_N"][on]
    assert np.all(np.diff(f) <= 0.0)
    single = np.interp(rec.t, h.t, single_element(h))
    assert np.abs(rec["force_N"] - single).max() <= 1e-12 * single.max()


def test_measured_ecoflex_ramp_end_to_end():
    """Fit (the fit issue) -> specific values -> MuJoCo patch of the specimen's face ->
    the measured curve. The specimen is a 50 mm cylinder (tests/data SOURCE.md): a
    square patch of the same 1963.5 mm^2 face under a larger flat punch, driven by the
    measured compression history. One least-squares start keeps it quick (the fitting tests
    cover the multi-start). Achieved RMSE 0.062 % of peak (the fit's own: 0.063 %)."""
    from tissuesim import fit

    curve = read_curve(ECOFLEX)
    area = np.pi * 0.025**2
    lumped = fit.fit("nonlinear-wiechert", [fit.prepare(curve)], starts=1).model
    side = np.sqrt(area)
    history = protocols.from_samples(curve.t - curve.t[0], np.maximum(curve.x, 0.0))
    grid = GridSpec(4, 4, side / 4, thickness=0.03, density=1070.0)
    spec = scene.SceneSpec(arm="mocap", indenter=Indenter("flat", 0.06), grid=grid)
    rec = palpate(Palpation(spec, lumped.scaled(1.0 / area), history))
    measured = np.interp(rec.t, curve.t - curve.t[0], curve.f)
    rmse = np.sqrt(np.mean((rec["force_N"] - measured) ** 2))
    assert rmse <= 1e-3 * curve.f.max()


def test_sliding_leaves_a_relaxing_trail():
    """A 5 mm sphere pressed 2 mm, then moved 10 mm sideways at 10 mm/s and held: the
    nodes it leaves recover at the tissue's own pace (free, zero force, their depth
    falling), and the total force stays smooth. Bound on a step's force change: nodes
    enter and leave contact continuously, so the force moves by at most what one rim
    node carries (F / N, N about 200 nodes in contact) over the cell / (v h) = 50 steps
    it takes to cross a cell: 1e-4 F; asserted 1e-3 F (achieved 2.6e-5 F; the force
    itself varies by 0.03 % while sliding)."""
    n, cell = 48, 0.024 / 48
    grid = GridSpec(n, n, cell)
    session = Session(scene.SceneSpec(arm="mocap", indenter=SPHERE, grid=grid), LIVER)
    dt = session.timestep
    t = np.arange(-0.05, 2.0 + dt / 2, dt)
    x = np.interp(t, [0.0, 0.5, 0.6, 1.6, 2.0], [-5e-3, -5e-3, -5e-3, 5e-3, 5e-3])
    depth = np.interp(t, [-0.05, 0.0, 0.5], [-0.5e-3, 0.0, 2e-3])
    path = ContactPath(t, np.column_stack([x, np.zeros_like(t), -depth]))
    rec = session.run(KinematicDriver(path), frames_every=100)
    f = rec["force_N"]
    sliding = (rec.t > 0.6) & (rec.t < 1.6)
    assert np.all(np.isfinite(f)) and f[sliding].min() > 0.99 * f[sliding].max()
    assert np.abs(np.diff(f))[sliding[1:]].max() <= 1e-3 * f[sliding].max()
    # the trail: nodes around the start point, released when the sphere left
    xy = grid.node_xy()
    trail = np.linalg.norm(xy - [-5e-3, 0.0], axis=1) < 1e-3
    late = rec.frames_t >= 1.7
    d = rec.frames[late][:, trail]
    assert np.all(d > 0) and np.all(np.diff(d, axis=0) < 0)  # still dented, recovering
    assert np.abs(session.tissue.elements.force[trail]).max() <= 1e-12  # free: no force


def test_elements_advance_once_per_step_whatever_mujoco_calls():
    """Extra mj_forward calls (viewers, sensors) must not advance the element states.

    The grid's elements are replayed through a fresh engine from the node depths
    MuJoCo produced, one 1 ms step per physics step: identical forces with MuJoCo's
    contact (the same code path), and to the quasi-static kernel's vectorised
    exponential (an ulp; achieved 4e-16) with the tissue's own contact. A second
    advance within a step would change the forces by the relaxation of a step.
    """
    for contact in ("tissue", "mujoco"):
        grid = GridSpec(3, 3, 0.005)
        sc = scene.build(
            scene.SceneSpec(arm="mocap", indenter=FLAT, grid=grid, clearance=0.0, contact=contact)
        )
        model = sc.compile()
        data = mujoco.MjData(model)
        tissue = sc.tissue(model, LIVER)
        sc.reset_home(model, data)
        replay = Elements(LIVER.scaled(grid.cell_area).network().tile(grid.n))
        with tissue.attached():
            mujoco.mj_forward(model, data)
            replay.step(tissue.depths(data), 0.0)
            for k in range(400):
                sc.set_mocap_depth(model, data, min(k, 300) * 1e-5)
                mujoco.mj_step(model, data)
                for _ in range(3):  # the first of these sees a new time and advances the elements
                    mujoco.mj_forward(model, data)
                tissue.check(data)
                replay.step(tissue.depths(data), 1e-3)
                if contact == "mujoco":
                    assert np.array_equal(replay.force, tissue.elements.force)
                else:
                    assert replay.force == pytest.approx(tissue.elements.force, rel=1e-14)
        assert tissue.reaction > 0


def test_overflowing_tissue_fails_loudly():
    """The tissue's own contact reports the overflow as such; on MuJoCo's contact path the
    element stiffens first faster than the nodes' implicit stiffness follows (5.3 times
    within a step), which it refuses: unrefused, the nodes were thrown off the punch and
    the run ended with no force and no error."""
    absurd = LIVER.replace(kappa0=1e6)
    with pytest.raises(ModelValidityError, match="outside the model's validity"):
        run("mocap", 2, tissue=absurd)
    with pytest.raises(SimulationError, match="stiffened from"):
        run("mocap", 2, tissue=absurd, contact="mujoco")


def test_an_arm_that_cannot_follow_its_plan_is_an_error():
    """A tissue too stiff for the PSM's insertion servo (9.9 N force limit): the arm
    stalls short of the commanded depth, and the run says so instead of recording a
    palpation that never happened."""
    stiff = LIVER.scaled(300.0)
    with pytest.raises(SimulationError, match="cannot follow its plan"):
        run("psm", 4, tissue=stiff, frames_every=0)


@pytest.mark.parametrize("arm", ["psm", "ur5", "panda"])
def test_the_stiffest_published_tissue_is_stable_on_every_arm(arm):
    """The stiffest set with a surface in the library (Table 4.1, Leong's liver: 3.4e7
    N/m^3 at 4 mm) at its deepest published indentation (7 mm, strain 0.7), on a 6 x 6 mm
    patch so that the force (8.4 N) stays within the PSM's insertion limit (9.9 N),
    1 ms steps: the reaction equals the element under the arm's own depth (achieved
    6e-16 PSM, 1.3e-7 UR5 and 2.5e-7 Panda, whose tools tilt by microradians), and
    MuJoCo never warns."""
    stiffest = max(
        (e for e in library.entries().values() if e.status.usable and e.area_m2),
        key=lambda e: e.specific_params().k0 if e.model == "wiechert" else 0.0,
    )
    assert stiffest.name == "leong-liver"
    leong = stiffest.specific_params()
    side = 0.006
    h = protocols.ramp_hold(7e-3, 750e-3 / 60, 0.3, 1e-3)
    rec = run(
        arm, 6, Indenter("flat", 0.01), history=h, tissue=leong, cell=side / 6, frames_every=0
    )
    history = protocols.from_samples(rec.t, np.maximum(rec["depth_m"], 0.0))
    expected = simulate(leong.scaled(side**2), history).force
    on = rec.t > 0.01
    assert np.abs(rec["force_N"] - expected)[on].max() <= 3e-6 * expected.max()
    assert rec["force_N"][-1] > 7.0


def _leong_on_mujoco_nodes(thickness):
    """Leong's liver pressed 7 mm on a 6 x 6 mm patch of MuJoCo nodes: the recording and
    the element under the punch's depth."""
    leong = library.get("leong-liver").specific_params()
    h = protocols.ramp_hold(7e-3, 750e-3 / 60, 0.3, 1e-3)
    rec = run(
        "mocap",
        6,
        Indenter("flat", 0.01),
        history=h,
        tissue=leong,
        cell=0.001,
        frames_every=0,
        contact="mujoco",
        thickness=thickness,
    )
    history = protocols.from_samples(rec.t, np.maximum(rec["depth_m"], 0.0))
    return rec, simulate(leong.scaled(0.006**2), history).force


def test_the_stiffest_published_tissue_is_stable_on_the_mujoco_node_path():
    """The node path's implicit element stiffness (inertia k_t h^2 on each node) with the
    stiffest set (Leong's liver, Table 4.1) at 7 mm, 20 mm thick: no MuJoCo warning, and
    the reaction follows the element under the punch's depth within 2 % (achieved 0.76 %:
    the nodes sink into the soft contact, this path's known artefact)."""
    rec, expected = _leong_on_mujoco_nodes(0.02)
    on = rec.t > 0.01
    assert np.abs(rec["force_N"] - expected)[on].max() <= 0.02 * expected.max()


@pytest.mark.parametrize("thickness", [0.012, 0.005, 0.002], ids=["12mm", "5mm", "2mm"])
def test_the_mujoco_node_path_holds_a_stiff_tissue_on_light_nodes(thickness):
    """The same press on thinner patches, lighter nodes (13, 5.3 and 2.1 mg; k_t h^2 = 2.6,
    6.3 and 16 times the mass, where an explicit step diverges): within 2 % of the
    element (achieved 0.80 %, 0.94 %, 1.3 %). With the implicit stiffness as node damping
    k_t h instead of inertia k_t h^2, MuJoCo's contact solver did not see it: the nodes
    overshot the punch's face at the start of the hold, were thrown through the punch,
    and the force fell to 2e-5 N with no error."""
    rec, expected = _leong_on_mujoco_nodes(thickness)
    on = rec.t > 0.01
    assert np.abs(rec["force_N"] - expected)[on].max() <= 0.02 * expected.max()


def test_each_node_step_is_the_backward_euler_step_the_contact_solver_sees():
    """The node path's implicit element stiffness, step by step, under a punch pressing
    Leong's liver into light nodes (13 mg, k_t h^2 = 2.6 masses): each node's mass-matrix entry
    is its mass plus k_t h^2 of the step before (k_t from a separate replay of the
    elements through the node depths MuJoCo produced), its velocity change is the
    linearised backward-Euler step ``h (F_n - k_t h v_n + weight - bias + f_c)`` over that
    inertia (achieved: exact, and 2.5e-17 of the largest contact impulse), and it equals
    the acceleration MuJoCo's contact solver chose (achieved 9.7e-6: the solver's
    convergence). With the stiffness as node damping the solver's acceleration was 3.6x
    the motion (the contact was set for the bare mass) and the nodes were thrown."""
    leong = library.get("leong-liver").specific_params()
    grid = GridSpec(3, 3, 0.001, thickness=0.012)
    spec = scene.SceneSpec(
        arm="mocap", indenter=Indenter("flat", 0.01), grid=grid, clearance=0.0, contact="mujoco"
    )
    sc = scene.build(spec)
    model = sc.compile()
    data = mujoco.MjData(model)
    tissue = sc.tissue(model, leong)
    sc.reset_home(model, data)
    h = model.opt.timestep
    dofs = tissue.dadr
    mass = grid.density * grid.thickness * grid.cell**2  # no membrane: the physical mass
    replay = Elements(leong.scaled(grid.cell_area).network().tile(grid.n))
    M = np.zeros((model.nv, model.nv))
    kt = np.zeros(grid.n)  # the tangent in this step's mass matrix
    path = protocols.ramp_hold(3e-3, 750e-3 / 60, 0.1, h)
    with tissue.attached():
        for k in range(1, path.t.size):
            sc.set_mocap_depth(model, data, path.x[k])
            z, v = data.qpos[tissue.qadr].copy(), data.qvel[dofs].copy()
            mujoco.mj_step(model, data)
            tissue.check(data)
            replay.step(-z, h if k > 1 else 0.0)  # the first step evaluates the nodes at rest
            mujoco.mj_fullM(model, data, M)
            inertia = np.diag(M)[dofs]
            assert inertia == pytest.approx(mass + kt * h**2, rel=1e-15)
            impulse = h * data.qfrc_constraint[dofs]
            smooth = replay.force + mass * -model.opt.gravity[2] - kt * h * v
            dv = data.qvel[dofs] - v
            step = h * (smooth - data.qfrc_bias[dofs]) + impulse
            assert np.abs(inertia * dv - step).max() <= 1e-12 * max(np.abs(impulse).max(), 1e-9)
            solver = data.qacc[dofs]
            assert np.abs(dv / h - solver).max() <= 1e-3 * max(np.abs(solver).max(), 1e-9)
            kt = np.maximum(replay.tangent_stiffness(), 0.0) if k > 1 else kt
    assert data.ncon == grid.n and tissue.reaction > 0.5  # still pressed at the end


def test_the_arm_feels_the_tissue_stiffness_implicitly():
    """MuJoCo's implicit damping from the three coupling tendons is ``h J^T K J``: the
    tendon Jacobians MuJoCo computes are the coefficients the tissue wrote, and they
    carry the contact stiffness through the indenter body's Jacobian (achieved 4.6e-8 of
    the largest entry: coefficients are written from one step's configuration and used
    in the next)."""
    session = Session(
        scene.SceneSpec(arm="psm", indenter=SPHERE, grid=GridSpec(8, 8, 0.0025), clearance=5e-4),
        LIVER,
    )
    h = protocols.ramp_hold(2e-3, 750e-3 / 60, 0.05, 1e-3)
    path = ContactPath.press(h, (0.001, 0.0), 5e-4, session.timestep)
    from tissuesim.drivers.planned_arm import PlannedArmDriver

    session.run(PlannedArmDriver(path), frames_every=0)
    m, d, tissue = session.model, session.data, session.tissue
    mujoco.mj_forward(m, d)  # the tendon Jacobians of the last coefficients
    ids = [
        m.tendon(n).id for n in ("tissue/implicit_fz", "tissue/implicit_tx", "tissue/implicit_ty")
    ]
    ten_J = d.ten_J.reshape(m.ntendon, m.nv)[ids]
    jacp, jacr = np.zeros((3, m.nv)), np.zeros((3, m.nv))
    mujoco.mj_jacBodyCom(m, d, jacp, jacr, tissue.body)
    J = np.vstack([jacp[2], jacr[0], jacr[1]])
    K = tissue._K
    assert K[0, 0] > 1.0  # in contact: 3 N/m
    assert np.all(m.tendon_damping[ids] == session.timestep)
    assert np.array_equal(ten_J, tissue._implicit[4])
    expected = J.T @ K @ J
    assert np.abs(ten_J.T @ ten_J - expected).max() <= 1e-6 * np.abs(expected).max()


def test_cli_palpate_writes_csv_plot_and_summary(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert main(["palpate", "--arm", "mocap", "--grid", "4", "--hold", "0.2s", "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    data = read_si_curve(tmp_path / "tissuesim-out" / "palpate.csv")
    assert data.t[0] == 0.0 and data.f.max() == pytest.approx(summary["peak_force_N"], rel=1e-15)
    assert (tmp_path / "tissuesim-out" / "palpate.png").stat().st_size > 0
    header = (tmp_path / "tissuesim-out" / "palpate.csv").read_text().splitlines()[0]
    assert header.startswith("time_s,depth_m,force_N,contact_force_N,arm_force_N,depth_cmd_m")
    single = simulate(LIVER.scaled(AREA), protocols.ramp_hold(4e-3, 100e-3 / 60, 0.2, 1e-3))
    assert summary["peak_force_N"] == pytest.approx(single.peak_force, rel=1e-12)
    assert summary["contact"] == "tissue"


def test_cli_palpate_mujoco_contact(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    argv = [
        "palpate",
        "--arm",
        "mocap",
        "--grid",
        "4",
        "--hold",
        "0.2s",
        "--json",
        "--contact",
        "mujoco",
        "--rerun",
        "off",
        "--no-plot",
    ]
    assert main(argv) == 0
    summary = json.loads(capsys.readouterr().out)
    single = simulate(LIVER.scaled(AREA), protocols.ramp_hold(4e-3, 100e-3 / 60, 0.2, 1e-3))
    assert summary["contact"] == "mujoco"
    assert summary["final_force_N"] == pytest.approx(single.final_force, rel=1e-3)


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--grid", "0"], "grid"),
        (["--cell", "0mm"], "cell size"),
        (["--lateral", "-1N/m"], "lateral"),
        (["--tissue", "phase1-A-silicone-0oil"], "no reference area"),
        (["--tissue", "nonsense"], "unknown tissue"),
        (["--depth", "4"], "no unit"),
        (["--out", "/nonexistent/x.csv"], "does not exist"),
        (["--protocol", "step"], "invalid choice"),
        (["--contact", "magic"], "invalid choice"),
    ],
)
def test_bad_palpate_input_is_one_line(argv, message, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert main(["palpate", "--arm", "mocap", "--grid", "2", "--hold", "0.1s", *argv]) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1
    assert not (tmp_path / "tissuesim-out" / "palpate.csv").exists()
