"""The tissue's pieces without a scene: grid, indenter shapes, membrane, contact kernel."""

import math
from typing import NamedTuple

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from tissuesim.errors import SceneError
from tissuesim.rheology import (
    Elements,
    Kelvin,
    KelvinVoigt,
    NonlinearWiechert,
    TwoPhaseWiechert,
    kernel,
)
from tissuesim.tissue import GridSpec
from tissuesim.tissue.membrane import laplacian, laplacian_matrix
from tissuesim.tissue.quasistatic import _contact_wrench, _implicit_coefficients
from tissuesim.tissue.shapes import POLYTOPE, SPHERE, Shape, lowest_points, shape_of

LIVER = NonlinearWiechert(  # Table 4.4, nonlinear
    k0=2.03, k1=0.438, k2=0.102, b1=5073.0, b2=39.24, kappa0=909.9, kappa1=1522.0, kappa2=81.18
)
KELVIN_VOIGT = KelvinVoigt(k=2.0e3, b=40.0)  # a parallel damper, no branch (nb = 0)
SAMPLE_12 = NonlinearWiechert(  # Table 6.3, sample 12: the stiffest published branches
    k0=18.79, k1=5.65, k2=0.17, b1=0.29, b2=0.07, kappa0=226.61, kappa1=355.52, kappa2=431.72
)


def test_grid_geometry():
    g = GridSpec(4, 2, 0.001, thickness=0.02, density=1000.0)
    assert g.size == (0.004, 0.002) and g.n == 8 and g.cell_area == pytest.approx(1e-6)
    xy = g.node_xy()
    assert np.allclose(xy.mean(axis=0), 0.0) and np.allclose(np.diff(xy[:4, 0]), 0.001)
    assert np.allclose(xy[g.centre_node()], [-0.0005, -0.0005])
    with pytest.raises(SceneError, match="cell size"):
        GridSpec(4, 4, 0.0)


@pytest.mark.parametrize("fixed", [False, True])
def test_the_two_membrane_operators_agree(fixed, rng):
    """The MuJoCo-node path's neighbour sums and the quasi-static path's matrix are one
    operator: ``L z = -laplacian(z)`` (written independently: slices vs a sparse matrix)."""
    z = rng.normal(size=(5, 7))
    L = laplacian_matrix(7, 5, fixed)
    assert np.allclose(L @ z.ravel(), -laplacian(z, fixed).ravel(), rtol=0, atol=1e-13)
    assert abs(L - L.T).max() == 0.0
    row_sums = np.asarray(L.sum(axis=1)).ravel()
    if fixed:  # edge nodes lean on the undisturbed surface outside: 1 per missing neighbour
        assert row_sums.sum() == 2 * (7 + 5)
    else:  # free edges: internal forces only, no net force on the patch
        assert np.all(row_sums == 0.0)


def _lowest_by_search(half, R, c, x, y):
    """Lowest z of the box (half-sizes ``half``, pose R, c) on the vertical line (x, y),
    found by testing points for being inside it: a scan along the line, then bisection
    (independent of the code's slab intersection)."""

    def inside(z):
        return bool(np.all(np.abs(R.T @ (np.array([x, y, z]) - c)) <= half))

    zs = np.linspace(c[2] - 0.05, c[2] + 0.05, 20_001)
    q = (np.column_stack([np.full_like(zs, x), np.full_like(zs, y), zs]) - c) @ R
    hits = np.flatnonzero(np.all(np.abs(q) <= half, axis=1))
    if hits.size == 0:
        return math.inf
    hi = zs[hits[0]]
    lo = hi - (zs[1] - zs[0])
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if inside(mid) else (mid, hi)
    return hi


def test_lowest_points_of_a_tilted_box(rng):
    """Ray-polytope intersection against an inside-test search along the line: to 1e-12 m
    (achieved 2e-18 over 44 lines that hit it; 56 miss it)."""
    half = np.array([0.01, 0.006, 0.0025])
    planes = np.vstack([np.column_stack([np.eye(3), half]), np.column_stack([-np.eye(3), half])])
    shape = Shape(POLYTOPE, planes)
    checked = 0
    for _ in range(5):
        R = Rotation.from_rotvec(rng.normal(0, 0.4, 3)).as_matrix()
        c = rng.normal(0, 0.003, 3)
        xy = rng.uniform(-0.012, 0.012, (20, 2))
        out = np.empty(20)
        lowest_points(shape, c, R.ravel(), *xy.T.copy(), out)
        for (x, y), z in zip(xy, out, strict=True):
            expected = _lowest_by_search(half, R, c, x, y)
            if math.isinf(expected):
                assert z == math.inf
                continue
            assert z == pytest.approx(expected, abs=1e-12)
            checked += 1
    assert checked > 20


def test_lowest_points_of_an_upright_box_and_a_line_beside_it():
    """An untilted box: its side faces are vertical (N_z = 0), so a line beside the box is
    excluded by a side face alone: +inf there, the bottom face's height inside."""
    half = np.array([0.01, 0.006, 0.0025])
    planes = np.vstack([np.column_stack([np.eye(3), half]), np.column_stack([-np.eye(3), half])])
    c = np.array([0.002, -0.001, 0.004])
    xy = np.array([[0.002, -0.001], [0.0119, 0.0049], [0.0121, 0.0], [0.0, -0.0071]])
    out = np.empty(4)
    lowest_points(Shape(POLYTOPE, planes), c, np.eye(3).ravel(), *xy.T.copy(), out)
    assert out[:2] == pytest.approx(c[2] - half[2], abs=1e-15)
    assert out[2] == math.inf and out[3] == math.inf


def test_lowest_points_of_a_tilted_cylinder_against_a_search(rng):
    """The stem: a cylinder as its circumscribed prism, against a brute-force search of the
    lowest point of the true cylinder on each vertical line (the prism is at most
    r (1 / cos(pi/48) - 1) wider: its lowest point lies at most that much lower)."""
    import mujoco

    xml = """<mujoco><worldbody><geom name="c" type="cylinder" size="0.002 0.005"/>
             </worldbody></mujoco>"""
    shape = shape_of(mujoco.MjModel.from_xml_string(xml), 0)
    R = Rotation.from_euler("xy", [0.3, -0.2]).as_matrix()
    c = np.array([0.001, 0.0, 0.006])
    xy = np.column_stack([rng.uniform(-0.002, 0.003, 40), rng.uniform(-0.002, 0.002, 40)])
    out = np.empty(len(xy))
    lowest_points(shape, c, R.ravel(), *xy.T.copy(), out)
    # the true cylinder along each vertical line: the lowest sample of 0.2 um steps inside it
    t = np.arange(-0.002, 0.014, 2e-7)
    caps = 0
    for (x, y), low in zip(xy, out, strict=True):
        local = (np.column_stack([np.full_like(t, x), np.full_like(t, y), t]) - c) @ R
        radial, axial = np.hypot(local[:, 0], local[:, 1]), np.abs(local[:, 2])
        inside = (radial <= 0.002) & (axial <= 0.005)
        if not inside.any():
            assert math.isinf(low) or low > t[0]  # missed, or through the prism's corners only
            continue
        entry = int(np.argmax(inside))
        assert low <= t[entry] + 3e-7  # the prism contains the cylinder: never higher
        if radial[entry] < 0.002 * (1 - 1e-3):  # entering through the end cap: exact
            caps += 1
            assert low == pytest.approx(t[entry], abs=3e-7)
        # through the curved wall the prism lies lower by its 0.2 % radial gap over the
        # wall's slope there: up to 47 um on these lines, grazing ones
    assert caps > 10


def test_a_small_sphere_pressed_past_its_radius_meets_the_tissue_with_its_stem():
    """A 1 mm ball on its 2 mm stem, pressed 1.5 mm: the stem's end, 1 mm above the ball's
    tip, presses every node within 2 mm of the axis 0.5 mm deep at least, none beyond
    the cells its rim crosses, and a linear bed pushes back with ``k`` times the volume
    the ball and the stem's end displace (``int max(0.5 mm, ball depth) dA`` over the
    disc)."""
    from tissuesim import protocols, scene
    from tissuesim.indenters import Indenter
    from tissuesim.palpation import Palpation, palpate

    k, R, d, stem = 5e5, 1e-3, 1.5e-3, 2e-3
    grid = GridSpec(32, 32, 0.016 / 32)
    spec = scene.SceneSpec(arm="mocap", indenter=Indenter("sphere", R), grid=grid)
    history = protocols.ramp_hold(d, 1e-3, 0.05, 1e-3)
    rec = palpate(Palpation(spec, KelvinVoigt(k=k, b=1e-6), history, frames_every=10))
    r = np.hypot(*grid.node_xy().T)
    depth = rec.frames[-1]
    assert np.all(depth[r < stem * 0.998] >= d - R - 1e-12)
    assert np.all(depth[r > stem + grid.cell / math.sqrt(2) + 1e-9] == 0.0)
    rho = np.linspace(0.0, stem, 20001)
    ball = d - (R - np.sqrt(np.maximum(R * R - rho * rho, 0.0)))
    volume = np.trapezoid(np.where(rho < R, np.maximum(ball, d - R), d - R) * 2 * np.pi * rho, rho)
    assert rec["force_N"][-1] == pytest.approx(k * volume, rel=0.01)  # achieved 0.15 %


def test_lowest_points_of_a_sphere():
    c, r = np.array([0.001, -0.002, 0.004]), 0.005
    xy = np.array([[0.001, -0.002], [0.004, -0.002], [0.0071, -0.002]])
    out = np.empty(3)
    lowest_points(Shape(SPHERE, np.zeros((0, 4)), r), c, np.eye(3).ravel(), *xy.T.copy(), out)
    assert out[0] == pytest.approx(c[2] - r, abs=1e-15)
    assert out[1] == pytest.approx(c[2] - math.sqrt(r**2 - 0.003**2), abs=1e-15)
    assert math.isinf(out[2])


def test_implicit_coefficients_carry_the_contact_stiffness(rng):
    """Tendons of coefficients L^T J and damping h give MuJoCo ``h J^T K J`` exactly,
    for contact stiffnesses of rank 1 to 3 (one node, a line, a patch)."""
    nv = 6
    jacp, jacr = rng.normal(size=(3, nv)), rng.normal(size=(3, nv))
    J = np.vstack([jacp[2], jacr[0], jacr[1]])
    dofs = np.arange(nv)
    for rank in (1, 2, 3):
        W = rng.normal(size=(3, rank))
        K = W @ W.T
        coef = np.zeros((3, nv))
        _implicit_coefficients(K, jacp, jacr, dofs, coef)
        assert np.allclose(coef.T @ coef, J.T @ K @ J, rtol=1e-10, atol=1e-12)


def test_contact_wrench_is_the_sum_of_the_node_forces(rng):
    n = 50
    xy = rng.uniform(-0.01, 0.01, (n, 2))
    force, tangent = rng.uniform(0, 1, n), rng.uniform(0, 100, n)
    touch = (rng.uniform(size=n) < 0.6).astype(np.uint8)
    ref = np.array([0.001, -0.002, 0.01])
    wrench, K = np.zeros(3), np.zeros((3, 3))
    _contact_wrench(*xy.T.copy(), force, tangent, touch, ref, wrench, K)
    on = touch.astype(bool)
    r = np.column_stack([xy[on] - ref[:2], np.zeros(on.sum())])
    torque = np.cross(r, np.column_stack([np.zeros((on.sum(), 2)), force[on]])).sum(axis=0)
    assert wrench == pytest.approx([force[on].sum(), torque[0], torque[1]], rel=1e-12)
    w = np.column_stack([np.ones(on.sum()), r[:, 1], -r[:, 0]])
    assert np.allclose(K, (w.T * tangent[on]) @ w, rtol=1e-12)


class _Step(NamedTuple):
    x: np.ndarray  # node depths [m]
    force: np.ndarray  # [N]
    touch: np.ndarray  # in contact (1)
    tangent: np.ndarray  # consistent tangent [N/m]
    rate: np.ndarray  # depth rate [m/s]
    d: np.ndarray  # branch extensions [m]
    branch_forces: np.ndarray  # [N]
    fast: np.ndarray  # taken by the vectorised fast pass (1)


def _contact(net, s_history, dt, jumps=()):
    """Drive ``contact_advance`` through surface depths ``s_history`` ``(T, n)``, steps of
    ``dt`` [s] (0 at sample 0 and at the samples ``jumps``: ideal steps)."""
    e = Elements(net)
    touch = np.zeros(net.n, dtype=np.uint8)
    totals, scratch = np.zeros(2), kernel.contact_scratch(net.n, net.nb)
    out = []
    for k, s in enumerate(s_history):
        h = 0.0 if k == 0 or k in jumps else dt
        code = kernel.contact_advance(
            np.ascontiguousarray(s),
            h,
            e.pe,
            e.pb,
            e.pid,
            e.gated,
            e.se,
            e.sb,
            touch,
            totals,
            scratch,
        )
        assert code == 0
        assert totals[0] == e.force.sum() and totals[1] == e.x0.max()
        out.append(
            _Step(
                e.x0.copy(),
                e.force.copy(),
                touch.copy(),
                e.tangent_stiffness().copy(),
                e.rate.copy(),
                e.d.copy(),
                e.branch_forces.copy(),
                scratch[-1].copy(),
            )
        )
    return out


def _assert_same_state(step, driven, nodes=slice(None)):
    """The contact step's element state (of its ``nodes``) is the driven elements':
    depths bit for bit, the rest to the fast pass's exponential (an ulp of ``math.exp``;
    achieved 9.4e-16)."""
    assert np.array_equal(step.x[nodes], driven.x0)
    for got, want in (
        (step.force, driven.force),
        (step.tangent, driven.tangent_stiffness()),
        (step.d, driven.d),
        (step.branch_forces, driven.branch_forces),
        (step.rate, driven.rate),
    ):
        if want.size:  # (a network without branches has no branch state)
            assert np.abs(got[..., nodes] - want).max() <= 1e-14 * np.abs(want).max()


@pytest.mark.parametrize(
    ("model", "factors"),
    [
        (LIVER, np.linspace(0.5, 2.0, 5)),
        (LIVER, np.ones(5)),
        (SAMPLE_12, np.linspace(0.5, 2.0, 5)),
        (KELVIN_VOIGT, np.linspace(0.5, 2.0, 5)),
    ],
    ids=["liver-mixed", "liver-uniform", "sample12-mixed", "kelvin-voigt-mixed"],
)
def test_pressed_nodes_equal_the_elements_driven_to_the_surface(model, factors):
    """Where the indenter pushes, the contact step is the ordinary step: the element
    state (depths, forces, consistent tangents, branch extensions and forces, rates) of
    the driven elements. The liver takes the vectorised fast pass at every loading and
    holding step, with one parameter set (uniform) or one per node (mixed), and also
    while retracting slower than it relaxes (the force stays positive); so do sample 12's
    stiff branches (-h g' up to 0.2, beyond phi1's series range: the fast pass's doubled
    phi1)."""
    t = np.arange(0, 0.8, 1e-3)
    depth = np.interp(t, [0, 0.3, 0.5, 0.8], [0, 4e-3, 4e-3, 3.6e-3])  # retracts slowly
    net = model.network().scaled(factors)
    states = _contact(net, np.tile(depth[:, None], 5), 1e-3)
    driven = Elements(net)
    assert driven.pe.shape[1] == (1 if np.ptp(factors) == 0 else 5)
    for k, step in enumerate(states):
        driven.step(depth[k], 1e-3 if k else 0.0)
        if step.touch.all():
            _assert_same_state(step, driven)
    assert states[-1].touch.all()  # still pressed: both relax slower than this retraction
    fast = np.array([step.fast.all() for step in states])
    assert fast[1:].all() and not fast[0]  # step 0 is a jump (h = 0): node by node


def test_a_step_with_pressed_released_and_resting_nodes_treats_each_as_alone():
    """One step, three kinds of node (so the fast pass commits only some): two pressed
    along a ramp-hold (their whole state is the driven elements', as in
    :func:`_assert_same_state`), one released at step 200 (free: out of contact, force
    zero, recovering above its last depth), one never touched (exactly at rest)."""
    depth = np.interp(np.arange(0, 0.4, 1e-3), [0, 0.2, 0.4], [0, 3e-3, 3e-3])
    s = np.tile(depth[:, None], 4)
    s[200:, 2] = -np.inf
    s[:, 3] = -np.inf
    states = _contact(LIVER.network().tile(4), s, 1e-3)
    driven = Elements(LIVER.network().tile(2))
    for k, step in enumerate(states):
        driven.step(depth[k], 1e-3 if k else 0.0)
        assert np.array_equal(step.x[:2], driven.x0) and step.touch[:2].all() == (k > 0)
        if k:  # step 0 (a jump at the surface) leaves them untouched
            _assert_same_state(step, driven, nodes=slice(0, 2))
        assert step.touch[3] == 0 and step.x[3] == 0.0 and step.force[3] == 0.0
        assert not step.d[:, 3].any() and step.tangent[3] == 0.0
    released = states[200:]
    assert all(st.fast[:2].all() and not st.fast[2] and not st.touch[2] for st in released)
    assert max(abs(st.force[2]) for st in released) <= 1e-15
    assert 0.0 < released[-1].x[2] < released[0].x[2] < 3e-3


def test_an_unloading_node_is_fast_while_pressed_and_free_once_released():
    """A tissue that relaxes in 0.1 s, held at 4 mm for 0.8 s, then a jitter of 1e-9 m up
    and down (a held arm's), then lifted at 1 m/s. Jitter and the first lift step unload
    the node with its force still positive: the fast pass commits them (in the
    node-by-node path's state, see ``_assert_same_state``). From the second lift step the
    force at the indenter's surface would be negative (the relaxed branches go into
    tension): the nodes are free, out of contact, at force zero (achieved 5.6e-17 N),
    above the indenter, recovering."""
    slow = NonlinearWiechert(
        k0=50.0, k1=80.0, k2=30.0, b1=8.0, b2=3.0, kappa0=100.0, kappa1=200.0, kappa2=300.0
    )
    hold = np.interp(np.arange(0, 1.0, 1e-3), [0, 0.2, 1.0], [0, 4e-3, 4e-3])
    jitter = 4e-3 - 1e-9 * (np.arange(20) % 2)
    lift = np.linspace(4e-3, 0.0, 5)[1:]
    depth = np.concatenate([hold, jitter, lift])
    net = slow.network().tile(3)
    states = _contact(net, np.tile(depth[:, None], 3), 1e-3)
    fast = np.array([step.fast.all() for step in states])
    assert fast[1000:1021].all()  # the jitter and the first lift step
    driven = Elements(net)
    for k, step in enumerate(states[:1021]):
        driven.step(depth[k], 1e-3 if k else 0.0)
        if k >= 990:
            _assert_same_state(step, driven)
    released = states[1021:]
    assert not any(step.fast.any() or step.touch.any() for step in released)
    assert all(np.abs(step.force).max() <= 1e-15 for step in released)
    assert all((step.x > d).all() for step, d in zip(released, lift[1:], strict=True))
    assert released[-1].x[0] < released[0].x[0]


def test_an_ideal_step_of_the_indenter_is_the_elements_jump():
    """An instantaneous step of the surface (``h = 0``: springs follow, dampers stay), here
    1 mm deeper in the middle of a ramp that the fast pass was stepping, then 2 mm back
    up (the branch springs shift with it: still pressed): the contact step is the
    elements' jump (same state as :func:`Elements.step` with ``dt = 0``)."""
    depth = np.concatenate(
        [np.linspace(0, 3e-3, 201), [4e-3], np.full(50, 4e-3), [2e-3], np.full(50, 2e-3)]
    )
    jumps = (201, 252)
    net = LIVER.network().scaled(np.linspace(0.5, 2.0, 5))
    states = _contact(net, np.tile(depth[:, None], 5), 1e-3, jumps)
    driven = Elements(net)
    for k, step in enumerate(states):
        driven.step(depth[k], 0.0 if k == 0 or k in jumps else 1e-3)
        if step.touch.all():
            _assert_same_state(step, driven)
    assert all(states[k].touch.all() for k in jumps)
    assert states[201].force.min() > states[200].force.max()
    assert states[252].force.max() < states[251].force.min()


def test_a_node_the_indenter_only_touches_and_leaves_is_not_in_contact():
    """The indenter resting exactly on the undeformed surface pushes with no force; when it
    lifts off, the node is at rest and no longer counted as touched (the wrench's
    stiffness must not include it)."""
    s = np.array([[0.0], [0.0], [-1e-3], [0.0], [1e-3], [-1e-3]])
    steps = _contact(LIVER.network(), s, 1e-3)
    assert [int(st.touch[0]) for st in steps] == [0, 1, 0, 1, 1, 0]
    assert [st.force[0] == 0.0 for st in steps[:4]] == [True] * 4


def test_a_node_back_at_rest_is_a_fresh_node():
    """A node released after a press recovers freely; once it is back within 1e-15 m of
    rest (its branches too) it is at rest exactly (state undeformed, force 0), so a
    second press gives the first press's forces bit for bit."""
    fast = NonlinearWiechert(  # relaxation times of about 13 ms: back at rest in 0.5 s
        k0=50.0, k1=80.0, k2=30.0, b1=0.4, b2=0.2, kappa0=100.0, kappa1=200.0, kappa2=300.0
    )
    press = np.interp(np.arange(0, 0.3, 1e-3), [0, 0.2, 0.3], [0, 4e-3, 4e-3])
    s = np.concatenate([press, np.full(600, -np.inf), press])
    steps = _contact(fast.network(), s[:, None], 1e-3)
    rest = steps[899]
    assert rest.x[0] == 0.0 and rest.force[0] == 0.0 and not rest.d.any()
    first = np.array([st.force[0] for st in steps[1:300]])
    second = np.array([st.force[0] for st in steps[901:1200]])
    assert np.array_equal(first, second)


def test_a_released_node_recovers_as_the_free_element_does():
    """Standard linear solid, held at 4 mm then released: the free surface (force zero)
    recovers as ``x(t) = x(0+) exp(-t / tau)``, ``tau = b1 (k0 + k1) / (k0 k1)`` (the
    damper sees ``k0 k1 / (k0 + k1)``). The scheme moves the depth linearly over each
    step, so each free step multiplies the depth by exactly
    ``rho = (k0 e^{-lam h} + k1 p) / (k0 + k1 p)``, ``lam = k1/b1``,
    ``p = phi1(-lam h)`` (written out here from the scheme's definition): achieved to
    1.0e-12 relative over 400 steps (the free depth's Newton stops on a 1e-12 relative
    step; bound 10x); and ``rho`` is ``exp(-h / tau)`` to second order (achieved 2.4e-5
    relative after 0.4 s = 3 tau)."""
    sls = Kelvin(k0=50.0, k1=80.0, b1=4.0)
    dt = 1e-3
    press = np.interp(np.arange(0, 0.5, dt), [0, 0.2, 0.5], [0, 4e-3, 4e-3])
    s = np.concatenate([press, np.full(400, -np.inf)])  # then the indenter is gone
    states = _contact(sls.network(), s[:, None], dt)
    x = np.array([st.x[0] for st in states])
    touch = np.array([st.touch[0] for st in states])
    f = np.array([st.force[0] for st in states])
    release = press.size
    assert touch[1:release].all() and not touch[release:].any()  # (sample 0: at rest)
    # the free depth's Newton stops on a 1e-12 relative step: residual 5e-13 of the hold force
    assert np.max(np.abs(f[release:])) <= 5e-12 * f.max()
    lam = sls.k1 / sls.b1
    p = -np.expm1(-lam * dt) / (lam * dt)
    rho = (sls.k0 * np.exp(-lam * dt) + sls.k1 * p) / (sls.k0 + sls.k1 * p)
    m = np.arange(s.size - release - 1)
    free = x[release + 1 :]
    assert free == pytest.approx(free[0] * rho**m, rel=1e-11, abs=0)
    tau = sls.b1 * (sls.k0 + sls.k1) / (sls.k0 * sls.k1)
    assert free == pytest.approx(free[0] * np.exp(-m * dt / tau), rel=3e-5, abs=0)
    assert np.all(np.diff(x[release:]) < 0) and x[-1] > 0  # recovering, never above rest


def test_a_released_two_phase_node_recovers_through_its_engagement_depth():
    """Two-phase tissue (Eqs. 4.12-4.13: branches engaged beyond delta = 1.8 mm), held at
    4 mm and released: the free surface springs back to just above delta, where the
    engaged branches hold it, creeps up as they relax, and once it crosses delta (the
    force jumps there: the branches let go) only the undamped k0 spring is left, whose
    free position is rest. Free force zero throughout (achieved 3.5e-17 N, peak 0.56 N)."""
    m = TwoPhaseWiechert(k0=8.25, k1=90.88, k2=3.49, b1=80.09, b2=0.093, kappa0=601.1, delta=1.8e-3)
    press = np.interp(np.arange(0, 0.4, 1e-3), [0, 0.2, 0.4], [0, 4e-3, 4e-3])
    s = np.concatenate([press, np.full(400, -np.inf)])
    steps = _contact(m.network(), s[:, None], 1e-3)[400:]
    x = np.array([st.x[0] for st in steps])
    assert max(abs(st.force[0]) for st in steps) <= 1e-15
    assert not any(st.touch[0] for st in steps) and np.all(np.diff(x) <= 0)
    assert m.delta < x[0] < 1.1 * m.delta  # achieved 1.89 mm
    crossed = np.flatnonzero(x < m.delta)[0]  # achieved after 67 steps
    assert 10 < crossed < 300 and np.all(x[crossed:] == 0.0)


@settings(max_examples=25, deadline=None, derandomize=True, database=None)
@given(
    depth=st.floats(0.5e-3, 4e-3),
    rate=st.floats(1e-3, 2e-2),
    retract=st.floats(0.0, 1.0),
    stiff=st.floats(0.2, 5.0),
)
def test_the_indenter_never_gets_back_more_work_than_it_put_in(depth, rate, retract, stiff):
    """Passivity: along any loading-unloading history, the work the indenter has done
    (trapezoid of force x depth increments; pressed nodes move with it) covers the
    energy stored in the springs at every sample; the rest is dissipated. The
    trapezoid's error on a step is O(h^2 dF/dt dx/dt): the margin allowed is 1e-4 of
    the work done so far, plus 1e-15 J (achieved over 40 random histories: the
    smallest surplus (W - E) / W is +1.2e-5, early in the loading)."""
    dt = 1e-3
    t_ramp = depth / rate
    knots_t = [0, t_ramp, 1.5 * t_ramp, 2.5 * t_ramp, 3.0 * t_ramp]
    knots_x = [0, depth, depth, depth * retract, depth * retract]
    t = np.arange(0.0, knots_t[-1], dt)
    s = np.interp(t, knots_t, knots_x)
    net = LIVER.network().scaled(stiff * np.array([1.0, 0.3, 3.0]))
    e = Elements(net)
    touch, totals, scratch = np.zeros(3, dtype=np.uint8), np.zeros(2), kernel.contact_scratch(3, 2)
    work, f_prev, x_prev = 0.0, np.zeros(3), np.zeros(3)
    for k in range(t.size):
        f_touch = np.zeros(3)
        kernel.contact_advance(
            np.full(3, s[k]),
            dt if k else 0.0,
            e.pe,
            e.pb,
            e.pid,
            e.gated,
            e.se,
            e.sb,
            touch,
            totals,
            scratch,
        )
        f_touch[touch.astype(bool)] = e.force[touch.astype(bool)]
        work += float(np.sum(0.5 * (f_touch + f_prev) * (e.x0 - x_prev)))
        f_prev, x_prev = f_touch, e.x0.copy()
        stored = float(e.stored_energy().sum())
        assert work >= stored - 1e-4 * abs(work) - 1e-15


def test_kelvin_voigt_free_surface_creeps_back_by_backward_euler():
    """Kelvin-Voigt has no branch: the free node solves k x + b (x - x_n)/h = 0, a
    backward-Euler creep recovery, exactly (to rounding)."""
    kv = KelvinVoigt(k=100.0, b=2.0)
    s = np.concatenate([np.linspace(0, 2e-3, 101), np.full(50, -np.inf)])
    x = np.array([st.x[0] for st in _contact(kv.network(), s[:, None], 1e-3)])
    ratio = kv.b / (kv.b + kv.k * 1e-3)
    assert x[101:] == pytest.approx(x[100] * ratio ** np.arange(1, 51), rel=1e-12)


def test_the_layer_commit_steps_as_the_elements_do_or_changes_nothing():
    """``kernel.layer_commit`` (the layer's step of its elements to their equivalent
    depths): if no pressed element pulls, every element's state is the ordinary step's
    (``Elements.step``, bit for bit; a pressed element at rest too, on its first touch),
    but an element at rest left at depth 0 keeps its tangent; if pressed elements pull
    (their force at ``x`` negative), it returns how many, marks them, and leaves every
    array as it was, bit for bit (it steps the pressed ones first and puts them back)."""
    net = LIVER.network().tile(6)
    e, ref = Elements(net), Elements(net)
    ramp = np.array([1.0, 1.0, 1.0, 1.0, 0.0, 0.0]) * 2e-3  # the last two stay at rest
    for k, f in enumerate(np.linspace(0.0, 1.0, 50)):
        e.step(f * ramp, 1e-3 if k else 0.0)
        ref.step(f * ramp, 1e-3 if k else 0.0)
    tangents_at_rest = e.tangent_stiffness()[4:].copy()
    args = (1e-3, e.pe, e.pb, e.pid, e.gated, e.se, e.sb)
    active = np.array([True, True, False, False, True, True])
    pull, undo = np.zeros(6, dtype=np.bool_), np.empty((5 + 3 * net.nb, 6))
    # node 1 pressed but lifted above the surface (its springs in tension): it pulls;
    # node 4 is touched for the first time, node 5 is pressed at the surface
    x = np.array([2.1e-3, -0.2e-3, 1.9e-3, 2.0e-3, 0.5e-3, 0.0])
    se, sb = e.se.copy(), e.sb.copy()
    assert kernel.layer_commit(x, *args, active, pull, undo) == 1
    assert pull.tolist() == [False, True, False, False, False, False]
    assert np.array_equal(e.se, se) and np.array_equal(e.sb, sb)
    x[1] = 2.05e-3  # now no pressed node pulls: the ordinary step
    assert kernel.layer_commit(x, *args, active, pull, undo) == 0 and not pull.any()
    ref.step(x, 1e-3)
    assert np.array_equal(e.x0, ref.x0) and np.array_equal(e.force, ref.force)
    assert np.array_equal(e.d, ref.d) and np.array_equal(e.branch_forces, ref.branch_forces)
    assert np.array_equal(e.rate, ref.rate)
    got, want = e.tangent_stiffness(), ref.tangent_stiffness()
    assert np.array_equal(got[:5], want[:5]) and got[5] == tangents_at_rest[1]
    assert got[4] != tangents_at_rest[0]  # (stepped: its tangent is its own now)


@pytest.mark.parametrize(
    ("kappa0", "s", "fast"),
    [
        (172_500.0, [4e-3, 4e-3], [1, 1]),
        (172_500.0, [4e-3, -np.inf], [1, 0]),
        (200_000.0, [4e-3, 4e-3], [0, 0]),
    ],
    ids=["all-fast", "fast-and-free", "node-by-node"],
)
def test_a_force_that_overflows_is_reported_as_an_overflow_on_every_path(kappa0, s, fast):
    """A spring pushed far outside the law's validity (k0 = 1e12 N/m at 4 mm: kappa0 x =
    690, a force beyond the float range; or kappa0 x = 800, beyond the fast pass's
    exponential) returns 1, "not finite" (the tissue raises ModelValidityError), not 2,
    "did not converge", whichever path stepped the node: every node in the fast pass, the
    fast pass beside a free node, the node-by-node path."""
    e = Elements(LIVER.replace(k0=1e12, kappa0=kappa0).network().tile(2))
    touch, totals, scratch = np.zeros(2, dtype=np.uint8), np.zeros(2), kernel.contact_scratch(2, 2)
    args = (e.pe, e.pb, e.pid, e.gated, e.se, e.sb, touch, totals, scratch)
    assert kernel.contact_advance(np.zeros(2), 0.0, *args) == 0
    assert kernel.contact_advance(np.array(s), 1e-3, *args) == 1
    assert list(scratch[-1]) == fast and not np.isfinite(e.force[0])


def _guarded(a: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A copy of ``a`` at the start of a larger buffer, and the buffer's tail (a sentinel
    value): a write past the end of ``a`` lands in the tail."""
    buf = np.full(a.size + 64, 77, dtype=a.dtype)
    view = buf[: a.size].reshape(a.shape)
    view[...] = a
    return view, buf[a.size :]


@pytest.mark.parametrize("model", [KelvinVoigt(k=100.0, b=2.0), LIVER], ids=["no-branch", "liver"])
def test_the_contact_kernel_writes_only_into_its_arrays(model):
    """Memory safety (the compiled code checks no bounds): the contact step, with the
    work arrays of ``contact_scratch``, writes nothing past the end of any array, also for
    a network without branches (Kelvin-Voigt: zero-row branch arrays), while loading (the
    fast pass), holding and releasing (the node-by-node path)."""
    n = 3
    net = model.network().tile(n)
    e = Elements(net)
    arrays = [*kernel.contact_scratch(n, net.nb), np.zeros(n, dtype=np.uint8), np.zeros(2)]
    guarded = [_guarded(a) for a in arrays]
    *scratch, touch, totals = (view for view, _ in guarded)
    s = np.concatenate([np.linspace(0, 2e-3, 21), np.full(5, 2e-3), np.full(5, -np.inf)])
    for k, sk in enumerate(s):
        h = 1e-3 if k else 0.0
        code = kernel.contact_advance(
            np.full(n, sk), h, e.pe, e.pb, e.pid, e.gated, e.se, e.sb, touch, totals, tuple(scratch)
        )
        assert code == 0
        assert all(np.all(tail == 77) for _, tail in guarded)


OFFSETS = [(0.0, 0.0), (0.1e-3, 0.03e-3), (0.16e-3, 0.0), (0.3e-3, 0.2e-3)]  # [m]


@pytest.mark.parametrize("offset", OFFSETS)
def test_a_punch_smaller_than_the_patch_presses_with_its_area_wherever_it_is(offset):
    """Sub-cell footprint (columns): a 2 mm punch on 0.625 mm cells, anywhere, presses a
    linear spring bed with k A d (whole cells: +56 % / -12 % by where it sat, and a move
    of 0.16 mm changed the force by 78 %)."""
    from tissuesim import protocols, scene
    from tissuesim.indenters import Indenter
    from tissuesim.palpation import Palpation, palpate

    k, side, d = 5e5, 2e-3, 0.5e-3
    spec = scene.SceneSpec(
        arm="mocap", indenter=Indenter("flat", side), grid=GridSpec(32, 32, 0.02 / 32)
    )
    history = protocols.ramp_hold(d, 1e-3, 0.05, 1e-3)
    rec = palpate(Palpation(spec, KelvinVoigt(k=k, b=1e-6), history, at=offset))
    assert rec["force_N"][-1] == pytest.approx(k * side * side * d, rel=1e-3)  # achieved 2e-4
    assert rec["contact_force_N"][-1] == pytest.approx(rec["force_N"][-1], rel=1e-12)
