"""Scene composition: every variant steps cleanly, palpation plans are tracked, export works."""

import mujoco
import numpy as np
import pytest

from tissuesim import library, protocols, scene
from tissuesim.drivers.servo import ArmServo
from tissuesim.errors import SceneError, SimulationError
from tissuesim.indenters import KINDS, Indenter
from tissuesim.mjwarnings import raise_on_warnings
from tissuesim.palpation import Palpation, palpate
from tissuesim.tissue import CONTACT_MODES, GridSpec

ARMS = ("psm", "ur5", "panda")


@pytest.mark.parametrize("arm", ARMS)
@pytest.mark.parametrize("kind", KINDS)
def test_every_variant_steps_one_second_under_random_commands(arm, kind):
    """Menagerie's model test: bounded random controls, no MuJoCo warning."""
    sc = scene.build(scene.SceneSpec(arm=arm, indenter=Indenter.default(kind)))
    model = sc.compile()
    data = mujoco.MjData(model)
    sc.reset_home(model, data)
    rng = np.random.default_rng(0)
    lo, hi = model.actuator_ctrlrange.T
    for _ in range(int(1.0 / model.opt.timestep)):
        data.ctrl[:] = rng.uniform(lo, hi)
        mujoco.mj_step(model, data)
    raise_on_warnings(model, data)
    assert np.all(np.isfinite(data.qpos)) and data.time == pytest.approx(1.0)


@pytest.mark.parametrize("contact", list(CONTACT_MODES))
@pytest.mark.parametrize("arm", ("mocap", *ARMS))
def test_every_arm_indenter_and_contact_mode_palpates_one_second_cleanly(arm, contact):
    """1 s of palpation (pressed 1 mm at 100 mm/min, held) with every indenter on an
    8 x 8 patch of 0.5 mm cells: no MuJoCo warning (the session raises on any), a finite
    force that presses (the wedge's edge and the sphere reach the middle nodes)."""
    tissue = library.get("beef-liver-nonlinear-specific").specific_params()
    h = protocols.ramp_hold(1e-3, 100e-3 / 60, 0.4, 1e-3)
    for kind in KINDS:
        grid = GridSpec(8, 8, 5e-4)
        spec = scene.SceneSpec(arm=arm, indenter=Indenter.default(kind), grid=grid, contact=contact)
        rec = palpate(Palpation(spec, tissue, h))
        assert rec.t[-1] == pytest.approx(1.0, abs=1e-9)
        assert np.all(np.isfinite(rec.values)) and rec["force_N"][-1] > 0


def test_home_puts_the_contact_point_above_the_patch_centre():
    for arm in ARMS:
        spec = scene.SceneSpec(arm=arm, patch_center=(0.01, -0.02), clearance=0.004)
        sc = scene.build(spec)
        model = sc.compile()
        data = mujoco.MjData(model)
        sc.reset_home(model, data)
        assert np.allclose(data.site(sc.tcp_site).xpos, [0.01, -0.02, 0.004], atol=1e-9)


@pytest.mark.parametrize(
    ("arm", "rate"),
    [("psm", 100e-3 / 60), ("psm", 750e-3 / 60), ("ur5", 750e-3 / 60), ("panda", 750e-3 / 60)],
)
def test_position_servos_track_a_palpation_plan(arm, rate):
    """Tip within 0.1 mm of the plan at 1 ms steps (PSM: the dVRK's own joint gains)."""
    sc = scene.build(scene.SceneSpec(arm=arm))
    model = sc.compile()
    data = mujoco.MjData(model)
    sc.reset_home(model, data)
    h = protocols.ramp_hold(4e-3, rate, 0.3, 1e-3)
    depth = h.x - 4.5e-3  # ends 0.5 mm above the surface: no contact here
    plan = sc.arm.plan_palpation(sc.to_base(sc.p_surface_world), h.t, depth)
    qdot = np.gradient(plan.q, h.t, axis=0)
    for name, q in zip(sc.joint_names(), plan.q[0], strict=True):
        data.qpos[model.joint(name).qposadr[0]] = q
    mujoco.mj_forward(model, data)
    servo = ArmServo(sc, model)
    R, p0 = sc.T_world_base[:3, :3], sc.T_world_base[:3, 3]
    worst = 0.0
    for k in range(1, h.t.size):
        servo.command(data, plan.q[k], qdot[k])
        mujoco.mj_step(model, data)
        worst = max(
            worst, np.linalg.norm(data.site(sc.tcp_site).xpos - (R @ plan.p_tcp_base[k] + p0))
        )
    raise_on_warnings(model, data)
    assert worst <= 1e-4


def test_export_writes_a_loadable_model(tmp_path):
    sc = scene.build(scene.SceneSpec(indenter=Indenter.default("wedge")))
    path = sc.export(tmp_path / "scene.xml")
    exported = mujoco.MjModel.from_xml_path(str(path))
    compiled = sc.compile()
    assert (exported.nq, exported.nbody, exported.nmesh) == (compiled.nq, compiled.nbody, 1)
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == []


@pytest.mark.parametrize("contact", CONTACT_MODES)
def test_the_session_the_env_and_an_export_load_the_same_model(contact, tmp_path):
    """Physics options live in the world file beside the timestep, and the tissue is in
    the composed scene: what ``scene --export`` writes is what a session and the
    Gymnasium env step (before, both set the solver and islands on their own copy)."""
    from tissuesim.envs.palpate import PalpateEnv
    from tissuesim.session import Session

    spec = scene.SceneSpec(grid=GridSpec(6, 6, 0.02 / 6), contact=contact)
    exported = mujoco.MjModel.from_xml_path(str(scene.build(spec).export(tmp_path / "s.xml")))
    models = [Session(spec, library.get("beef-liver-A").specific_params()).model]
    if contact == "tissue":
        models.append(PalpateEnv(grid=6).model)
    for model in models:
        for name in ("timestep", "integrator", "solver", "disableflags", "iterations"):
            assert getattr(model.opt, name) == getattr(exported.opt, name), name
    session = models[0]
    counts = ("nbody", "ngeom", "ntendon", "nhfield", "npair", "nq")
    assert [getattr(session, c) for c in counts] == [getattr(exported, c) for c in counts]
    assert exported.opt.solver == mujoco.mjtSolver.mjSOL_NEWTON
    assert exported.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_ISLAND


def _model_arrays(model: mujoco.MjModel) -> dict:
    names = [a for a in dir(model) if not a.startswith("_")]
    return {a: getattr(model, a) for a in names if isinstance(getattr(model, a), np.ndarray)}


@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("contact", CONTACT_MODES)
def test_an_export_compiles_to_the_model_the_session_steps(contact, kind, tmp_path):
    """Every array of the exported model equals the compiled scene's, bit for bit
    (MuJoCo's XML writer prints 6 significant digits unless raised: node masses, node
    positions of 1/6 mm cells and the arm's inertias then differ by up to 3e-6 of
    their values). The wedge's mesh geom is the exception: MuJoCo writes back its pose
    from the compiled one, off by rounding (measured 1.2e-14 of the body's inertia)."""
    grid = GridSpec(6, 6, 0.02 / 6, lateral=0.5)
    sc = scene.build(scene.SceneSpec(indenter=Indenter.default(kind), grid=grid, contact=contact))
    exported = _model_arrays(mujoco.MjModel.from_xml_path(str(sc.export(tmp_path / "s.xml"))))
    compiled = _model_arrays(sc.compile())
    assert exported.keys() == compiled.keys()
    for name, value in compiled.items():
        if kind == "wedge" and value.dtype.kind == "f":
            assert exported[name] == pytest.approx(value, rel=1e-13, abs=1e-15), name
        else:
            assert np.array_equal(exported[name], value), name


def test_the_mujoco_contact_nodes_are_the_grid():
    """The node bodies against the grid and the formulas of tissuesim.tissue.mujoco_nodes,
    written out here: one body per node at its cell centre in the patch, on a slide joint
    along z, a point mass of max(density x thickness x cell area, 8 T h^2) with the
    sphere's inertia (not less than 1e-14 kg m^2), a contact sphere of 0.02 cells whose
    top is the surface, touching nothing but the indenter's face through one pair each
    with the face's own solref and solimp."""
    grid = GridSpec(5, 4, 0.001, lateral=20.0)  # a membrane heavy enough to scale the mass
    sc = scene.build(
        scene.SceneSpec(arm="mocap", patch_center=(0.01, -0.02), grid=grid, contact="mujoco")
    )
    model = sc.compile()
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    h = model.opt.timestep
    mass = max(grid.density * grid.thickness * grid.cell**2, 8.0 * grid.lateral * h**2)
    assert mass > grid.density * grid.thickness * grid.cell**2  # the scaled case
    r = 0.02 * grid.cell
    face = model.geom(sc.face_geom).id
    tissue = model.body("tissue").id
    xy = np.array([[x, y] for y in range(grid.ny) for x in range(grid.nx)]) + 0.5
    xy = (xy - [grid.nx / 2, grid.ny / 2]) * grid.cell + [0.01, -0.02]
    assert model.npair == grid.n
    for i in range(grid.n):
        body, joint, geom = model.body(f"node{i}"), model.joint(f"node{i}"), model.geom(f"node{i}")
        assert body.parentid[0] == tissue
        assert data.xpos[body.id] == pytest.approx([*xy[i], 0.0], abs=1e-15)
        assert body.mass[0] == mass
        assert body.inertia == pytest.approx([max(0.4 * mass * r**2, 1e-14)] * 3, rel=1e-15)
        assert joint.type[0] == mujoco.mjtJoint.mjJNT_SLIDE and list(joint.axis) == [0, 0, 1]
        assert geom.type[0] == mujoco.mjtGeom.mjGEOM_SPHERE and geom.size[0] == pytest.approx(r)
        assert data.geom_xpos[geom.id][2] + geom.size[0] == pytest.approx(0.0, abs=1e-18)
        assert (geom.contype[0], geom.conaffinity[0]) == (0, 0)
        assert {model.pair_geom1[i], model.pair_geom2[i]} == {face, geom.id}
        assert model.pair_dim[i] == 1
        assert list(model.pair_solref[i]) == list(model.geom_solref[face])
        assert list(model.pair_solimp[i]) == list(model.geom_solimp[face])


def test_warnings_are_errors():
    model = mujoco.MjModel.from_xml_string(
        "<mujoco><worldbody><body><freejoint/><geom size='0.1'/></body></worldbody></mujoco>"
    )
    data = mujoco.MjData(model)
    data.qvel[:] = 1e12  # diverges: MuJoCo resets and warns
    mujoco.mj_step(model, data)
    with pytest.raises(SimulationError, match="BADQVEL"):
        raise_on_warnings(model, data)


@pytest.mark.parametrize(
    ("kw", "message"),
    [
        ({"arm": "kuka"}, "unknown arm"),
        ({"patch_size": (0.0, 0.02)}, "patch sides"),
        ({"clearance": -1.0}, "clearance"),
    ],
)
def test_bad_specs(kw, message):
    with pytest.raises(SceneError, match=message):
        scene.build(scene.SceneSpec(**kw))
    with pytest.raises(SceneError, match="unknown indenter"):
        Indenter("cone")


def test_a_node_grid_beyond_mujocos_bodies_is_refused_before_it_is_built(tmp_path, capsys):
    """256 x 256 MuJoCo-contact nodes are more bodies than MuJoCo compiles (fewer than
    65 534): `scene --export` says so in one line, exit 2, and writes nothing (it ended
    in MuJoCo's ValueError traceback)."""
    from tissuesim.cli import main

    out = tmp_path / "scene.xml"
    code = main(["scene", "--export", str(out), "--grid", "256", "--contact", "mujoco"])
    err = capsys.readouterr().err
    assert code == 2 and "65548 bodies" in err and "Traceback" not in err
    assert not out.exists()
    with pytest.raises(SceneError, match="one body a node"):
        scene.build(scene.SceneSpec(grid=GridSpec(256, 256, 1e-4), contact="mujoco")).compile()
