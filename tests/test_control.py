"""TP model, LMI-designed PDC and closed-loop force control (thesis chapter 5)."""

import json

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.linalg import solve_discrete_are

from tissuesim import library
from tissuesim.cli import main
from tissuesim.control import closed_loop, pdc, qlpv, tp
from tissuesim.errors import ParameterError
from tissuesim.protocols import ramp_hold
from tissuesim.rheology import Elements
from tissuesim.simulate import simulate

PLANT = library.get("beef-liver-nonlinear").model_params()  # Table 4.4


@pytest.fixture(scope="module")
def model():
    return tp.transform(qlpv.force_error_system, [qlpv.TABLE_5_1_C0])


@pytest.fixture(scope="module")
def gains(model):
    return pdc.design([(S[:, :1], S[:, 1:]) for S in model.vertices()])


def test_polytopic_model_reproduces_the_qlpv_model(model):
    # affine in c0: exact up to round-off (achieved 1.0e-14; bound 10x)
    assert tp.exactness(model, qlpv.force_error_system, points=2001) <= 1e-13
    # the vertices are the domain's ends (Eq. 5.19) and the weights are convex
    ts = qlpv.TS
    assert [v[0, 1] for v in model.vertices()] == pytest.approx(
        [ts * qlpv.TABLE_5_1_C0[0], ts * qlpv.TABLE_5_1_C0[1]],
        rel=4e-11,  # achieved 4.2e-12
    )
    for c0 in np.linspace(*qlpv.TABLE_5_1_C0, 101):
        w = model.vertex_weights([c0])
        # achieved: smallest weight -1.8e-16, |sum - 1| <= 8.9e-16
        assert np.all(w >= -1e-14) and w.sum() == pytest.approx(1.0, abs=1e-14)


def test_three_parameter_tissue_qlpv_is_exact_too():
    """Eq. 5.2, affine in each of p1, p2, p3: a 2 x 2 x 2 polytope, exact."""
    system = qlpv.WiechertQLPV(PLANT).system
    m = tp.transform(system, [(0.9, 2.135), (0.9, 2.106), (0.9, 1594.8)], points=9)
    assert m.core.shape[:3] == (2, 2, 2)
    assert tp.exactness(m, system, points=60) <= 5e-12  # achieved 4.6e-13; bound 10x


def test_vertex_weights_blend_the_vertices_into_the_system():
    """Three parameters: the product weights are convex and their blend of the 8 vertex
    systems is the system (Eq. 5.3)."""
    system = qlpv.WiechertQLPV(PLANT).system
    m = tp.transform(system, [(0.9, 2.135), (0.9, 2.106), (0.9, 1594.8)], points=5)
    rng = np.random.default_rng(5)
    for p in rng.uniform([0.9, 0.9, 0.9], [2.135, 2.106, 1594.8], size=(20, 3)):
        w = m.vertex_weights(p)
        # the weights are non-negative (smallest 6.7e-5) and sum to 1 (achieved 3.6e-13, the
        # p3 axis spans 3 decades; bound 10x)
        assert w.shape == (8,) and np.all(w >= 0) and w.sum() == pytest.approx(1, abs=4e-12)
        blend = sum(wi * v for wi, v in zip(w, m.vertices(), strict=True))
        # achieved 1.0e-14 relative to the largest entry; bound 10x
        assert np.max(np.abs(blend - system(p))) <= 1e-13 * np.max(np.abs(system(p)))


def test_transform_ranks_and_refusals():
    """A parameter the system ignores gets one vertex (weight 1); a small-valued system is
    still rank 2; a dependence on 1, p, p^2 (rank 3) is refused, naming the parameter."""
    m = tp.transform(lambda p: 1e-3 * np.array([[1.0, p[1]]]), [(1.0, 2.0), (3.0, 4.0)])
    assert m.core.shape[:2] == (1, 2)
    assert np.all(m.weights[0] == 1.0) and m.weights[0].shape == (51, 1)
    assert np.sum(m.singular_values[1] > 1e-12 * m.singular_values[1][0]) == 2
    assert tp.exactness(m, lambda p: 1e-3 * np.array([[1.0, p[1]]])) <= 1e-13
    zero = tp.transform(lambda p: np.zeros((1, 2)), [(0.0, 1.0)])  # no dependence at all
    assert zero.core.shape == (1, 1, 2) and np.all(zero.core == 0)
    with pytest.raises(ParameterError, match=r"'p2'.*rank 3: only rank <= 2"):
        tp.transform(lambda p: np.array([[1.0, p[1], p[1] ** 2]]), [(1.0, 2.0), (0.0, 1.0)])


def test_exactness_reports_the_largest_relative_difference():
    """The TP model of 1e-3 [1, 1 + p] against the system 1e-3 [1, 1 + p^2] on [0, 1]: the
    relative difference p (1 - p) / (1 + p^2) peaks at p = sqrt(2) - 1 with
    (sqrt(2) - 1) / 2 = 0.20711."""
    m = tp.transform(lambda p: 1e-3 * np.array([[1.0, 1.0 + p[0]]]), [(0.0, 1.0)])
    worst = tp.exactness(m, lambda p: 1e-3 * np.array([[1.0, 1.0 + p[0] ** 2]]))
    assert worst == pytest.approx((np.sqrt(2) - 1) / 2, rel=1e-4)  # a 101-point grid


def test_a_scalar_affine_system_is_exact():
    """S(p) = 1 + p (1 x 1, one parameter): its unfolding is one column, rank 1, but convex
    weights need the constant in their span, so the model gets two vertices, the ends
    (was the mean, 0.5 off). Achieved 2e-16."""
    m = tp.transform(lambda p: np.array([[1.0 + p[0]]]), [(0.0, 1.0)])
    assert tp.exactness(m, lambda p: np.array([[1.0 + p[0]]])) <= 1e-12
    assert [float(v[0, 0]) for v in m.vertices()] == pytest.approx([1.0, 2.0], abs=1e-12)


@pytest.fixture(scope="module")
def loaded():
    """The plant after a fast ramp to 4 mm and 0.2 s of hold: both branches loaded."""
    e = Elements(PLANT.network())
    h = ramp_hold(4e-3, 50e-3, 0.2, 1e-3)
    for x, dt in zip(h.x, np.diff(h.t, prepend=h.t[0]), strict=True):
        e.step(x, dt)
    x0 = e.x0[0]
    x1, x2 = x0 - e.d[:, 0]
    return e, x0, x1, x2


def test_tangents_and_branch_rates_agree_with_the_engine(loaded):
    """c0 (Eq. 5.9) is the engine's elastic tangent; x_j' (Eq. 4.15) is the engine's damper
    rate f_j / b_j; c1, c2 are dF/dx_j of Eq. 4.16 (central differences)."""
    e, x0, x1, x2 = loaded
    c0, c1, c2 = qlpv.tangents(PLANT, x0, x1, x2)
    # the same formulas by another path: round-off (achieved 0 and 1.1e-16)
    assert c0 == pytest.approx(e.instantaneous_stiffness()[0], rel=1e-14)
    rates = qlpv.branch_rates(PLANT, x0, x1, x2)
    assert rates == pytest.approx(e.branch_forces[:, 0] / [PLANT.b1, PLANT.b2], rel=1e-14)

    def force(y1, y2):  # Eq. 4.16
        m = PLANT
        return (
            m.k0 * x0 * np.exp(m.kappa0 * x0)
            + m.k1 * (x0 - y1) * np.exp(m.kappa1 * (x0 - y1))
            + m.k2 * (x0 - y2) * np.exp(m.kappa2 * (x0 - y2))
        )

    h = 1e-7  # [m] achieved 5.0e-9 and 1.7e-9: truncation (kappa h)^2 and round-off
    assert c1 == pytest.approx((force(x1 + h, x2) - force(x1 - h, x2)) / (2 * h), rel=5e-8)
    assert c2 == pytest.approx((force(x1, x2 + h) - force(x1, x2 - h)) / (2 * h), rel=5e-8)


SAMPLE_12 = library.get("phase2-12").model_params()  # Table 6.3: both branches fast


@pytest.mark.parametrize(("m", "achieved"), [(PLANT, 2.8e-6), (SAMPLE_12, 3.9e-6)])
def test_qlpv_form_reproduces_the_tissue_force(m, achieved):
    """Eq. 5.2 integrated as an ODE (x' = A(p(x)) x + B u, F = C(p(x)) x) under a ramp-hold
    gives the engine's force: the qLPV matrices are the tissue's equations (the liver's
    second branch barely moves in 0.5 s; sample 12's relax within it)."""
    qm = qlpv.WiechertQLPV(m)
    h = ramp_hold(4e-3, 50e-3, 0.5, 1e-3)

    def p_of(x):
        return (
            np.exp(m.kappa1 * (x[0] - x[1])),
            np.exp(m.kappa2 * (x[0] - x[2])),
            np.exp(m.kappa0 * x[0]),
        )

    def rhs(t, x, u):
        S = qm.system(p_of(x))
        return S[:3, :3] @ x + S[:3, 3] * u

    state, f_qlpv = np.zeros(3), [0.0]
    for (t0, t1), u in (((0.0, 0.08), 50e-3), ((0.08, h.t[-1]), 0.0)):  # ramp, then hold
        at = h.t[(h.t > t0) & (h.t <= t1)]
        sol = solve_ivp(
            rhs, (t0, t1), state, t_eval=at, args=(u,), method="Radau", rtol=1e-10, atol=1e-14
        )
        f_qlpv += [float(qm.system(p_of(x))[3, :3] @ x) for x in sol.y.T]
        state = sol.y[:, -1]
    f = simulate(m, h).force
    # the engine's 1 ms discretisation error on a 50 mm/s ramp dominates; bound 10x
    assert np.max(np.abs(np.array(f_qlpv) - f)) / np.max(f) < 10 * achieved


def test_c0_domain_spans_the_relaxed_and_the_just_stepped_tissue():
    """Its ends are the engine's elastic tangents at rest (x0 = 0) and right after an ideal
    step to the depth (dampers not yet moved), and every c0 on the way lies within."""
    lo, hi = qlpv.c0_domain(PLANT, 4e-3)
    rest = Elements(PLANT.network())
    assert lo == pytest.approx(rest.instantaneous_stiffness()[0], rel=1e-14)  # achieved 0
    stepped = Elements(PLANT.network())
    stepped.step(4e-3, 0.0)
    assert hi == pytest.approx(stepped.instantaneous_stiffness()[0], rel=1e-14)  # achieved 0
    e = Elements(PLANT.network())
    h = ramp_hold(4e-3, 20e-3 / 60, 10.0, 0.05)
    for x, dt in zip(h.x, np.diff(h.t, prepend=h.t[0]), strict=True):
        e.step(x, dt)
        assert lo <= e.instantaneous_stiffness()[0] <= hi


def test_lmis_are_feasible_and_the_gains_stabilise_everywhere(model, gains):
    # at the stiff end |1 - Ts c0 F| is close to 1 by design (achieved 0.99964)
    for c0 in np.concatenate([qlpv.TABLE_5_1_C0, np.linspace(*qlpv.TABLE_5_1_C0, 2001)]):
        S = qlpv.force_error_system([c0])
        F = gains.gain(model.vertex_weights([c0]))
        assert pdc.spectral_radius(S[:, :1], S[:, 1:], F) < 1.0
    for A, B in [(S[:, :1], S[:, 1:]) for S in model.vertices()]:
        for F in gains.gains:  # every vertex with every vertex gain
            assert pdc.spectral_radius(A, B, F) < 1.0


def _spring_mass(k: float, ts: float = 0.01) -> tuple[np.ndarray, np.ndarray]:
    """Forward-Euler mass (50 g) on a spring k [N/m] (negative: open-loop unstable) with
    a damper 0.01 N s/m; states position [m] and velocity [m/s], input force [N]."""
    m, c = 0.05, 0.01
    return np.array([[1.0, ts], [-ts * k / m, 1.0 - ts * c / m]]), np.array([[0.0], [ts / m]])


TWO_STATE = [_spring_mass(-40.0), _spring_mass(-5.0)]  # open-loop spectral radii 1.28, 1.10


@pytest.mark.parametrize(("lq", "alpha"), [(False, 0.98), (False, None), (True, 1.0)])
def test_multi_state_design_certifies_every_blend(lq, alpha):
    """A two-state polytope, where X is far from the identity (eigenvalues 0.046 and 0.94
    for alpha 0.98, 1.07 and 2827 with LQ): a gain recovered as M X instead of M X^-1
    gives spectral radii of 2 to 1e6 here."""
    g = pdc.design(TWO_STATE, lq=lq) if alpha is None else pdc.design(TWO_STATE, alpha, lq)
    alpha = 1.0 if alpha is None else alpha  # the default: plain stability
    assert g.alpha == alpha and g.status == "optimal" and g.solve_time_s > 0
    assert (g.gamma is None) != lq
    X = np.linalg.inv(g.P)
    # M X^-1 and M X differ unless X^2 = I (the one-state design has X = 1)
    assert np.linalg.norm(X @ X - np.eye(2)) > 0.5
    for w in np.linspace(0.0, 1.0, 51):
        A = w * TWO_STATE[0][0] + (1 - w) * TWO_STATE[1][0]
        B = TWO_STATE[0][1]
        F = g.gain(np.array([w, 1 - w]))
        # decay rate: achieved 0.9786 (alpha 0.98), 0.8765 (alpha 1)
        assert pdc.spectral_radius(A, B, F) < alpha
        # the common Lyapunov function P decreases along every blend (achieved <= -1e-4 P)
        Acl = A - B @ F
        assert np.max(np.linalg.eigvalsh(Acl.T @ g.P @ Acl - alpha**2 * g.P)) < 0
        if lq:  # the guaranteed cost bounds the simulated LQ cost from x0 = (1, 1)
            x, cost = np.ones(2), 0.0
            for _ in range(3000):
                u = -F @ x
                cost += x @ x + u @ u
                x = Acl @ x
            assert cost <= g.gamma


def test_single_vertex_lq_design_is_the_discrete_lqr():
    """With one vertex the guaranteed-cost LMIs are tight: the gain is the LQ-optimal one and
    gamma the optimal cost x0^T P x0, P from scipy's discrete Riccati solver."""
    A, B = TWO_STATE[0]
    Q, R, x0 = np.diag([100.0, 1.0]), np.array([[0.1]]), np.array([0.5, -1.0])
    g = pdc.design([(A, B)], Q=Q, R=R, x0=x0)
    P = solve_discrete_are(A, B, Q, R)
    K = np.linalg.solve(R + B.T @ P @ B, B.T @ P @ A)
    # interior-point accuracy: gain 5.3e-5 (a flat optimum), cost 8.6e-8; bounds ~10x
    assert np.max(np.abs(g.gains[0] - K)) / np.max(np.abs(K)) < 5e-4
    assert g.gamma == pytest.approx(x0 @ P @ x0, rel=1e-6)


def test_identical_vertices_give_the_lqr_too():
    """Two copies of one system: the cross-vertex conditions must not cost anything."""
    A, B = TWO_STATE[0]
    g = pdc.design([(A, B), (A, B)])
    P = solve_discrete_are(A, B, np.eye(2), np.eye(1))
    assert g.gamma == pytest.approx(np.ones(2) @ P @ np.ones(2), rel=1e-6)  # achieved 4e-8


def test_a_solver_failure_is_a_design_error(monkeypatch):
    import cvxpy as cp

    def fail(self, *args, **kwargs):
        raise cp.SolverError("numerical trouble")

    monkeypatch.setattr(cp.Problem, "solve", fail)
    with pytest.raises(pdc.DesignError, match="LMI solver failed: numerical trouble"):
        pdc.design(TWO_STATE)


def test_smallest_feasible_decay_rate_is_the_analytic_one(model):
    """One state: the conditions read |1 - b_r F_r| <= alpha and
    |1 - (b_r F_s + b_s F_r) / 2| <= alpha; with rho = b_2 / b_1 and
    c = (rho + 1 / rho) / 2 the smallest feasible alpha is (c - 1) / (c + 1) (0.99928 for
    the Table 5.1 domain). A missing, doubled or halved cross term moves it."""
    vertices = [(S[:, :1], S[:, 1:]) for S in model.vertices()]
    rho = vertices[1][1][0, 0] / vertices[0][1][0, 0]
    c = (rho + 1 / rho) / 2
    alpha_min = (c - 1) / (c + 1)
    pdc.design(vertices, alpha=alpha_min + 3e-5, lq=False)  # feasible (switches within 1e-5)
    with pytest.raises(pdc.DesignError, match="infeasible"):
        pdc.design(vertices, alpha=alpha_min - 3e-5, lq=False)


def test_infeasible_design_is_a_clear_error(model):
    with pytest.raises(pdc.DesignError, match="infeasible"):
        # a decay rate faster than the slow vertex allows
        pdc.design([(S[:, :1], S[:, 1:]) for S in model.vertices()], alpha=0.5, lq=False)


def test_nominal_grasp_hold_release_tracks_within_5mN(model, gains):
    run = closed_loop.simulate(PLANT, model, gains, "nominal")
    assert run.stable and run.metrics["within_5mN"] == 1.0
    # deterministic run: achieved rms 2.56e-4 N, max 6.86e-4 N outside the spikes (bound 2x:
    # u_eq x 1.05 gives 6.3e-4 and 2.0e-3; no feedback 1.8e-3 and 2.6e-3)
    assert run.metrics["rms_error_N"] < 5e-4
    assert run.metrics["max_error_without_spikes_N"] < 1.4e-3
    assert run.force.max() == pytest.approx(0.5, rel=3e-5)  # achieved 3.2e-6


def test_feed_forward_alone_tracks_to_first_order_in_ts(model, gains):
    """With the feedback switched off, u_eq (Eq. 5.16) from a perfect reference model tracks
    the desired force up to its one-step discretisation error, which halves with Ts; a
    wrong u_eq (e.g. 5 % too large) leaves an error that does not shrink."""
    open_loop = pdc.PDC(np.zeros_like(gains.gains), gains.P, 1.0, None, 0.0, "no feedback")
    err = [
        closed_loop.simulate(PLANT, model, open_loop, "nominal", ts=ts).metrics["max_error_N"]
        for ts in (1e-3, 5e-4)
    ]
    assert err[0] / err[1] == pytest.approx(2.0, abs=0.1)  # achieved 1.946
    assert err[0] < 5e-3  # [N] achieved 2.64e-3 (bound 2x; u_eq x 1.05 gives ~2.5e-2)


def test_feedback_removes_a_force_error_at_the_designed_rate(model, gains):
    """Step to a constant desired force from rest: once the error is small (linear regime),
    each 1 ms step multiplies it by 1 - Ts c0 F(c0) (Eq. 5.17 with the PDC law), c0 being
    the plant's elastic tangent (the engine's, not the controller's formula)."""
    ts, fd = qlpv.TS, 0.3
    plant, ref = Elements(PLANT.network()), Elements(PLANT.network())
    x0, f, errors, expected = 0.0, 0.0, [], []
    lo, hi = qlpv.TABLE_5_1_C0
    for _ in range(250):
        x1, x2 = ref.x0[0] - ref.d[:, 0]
        u = closed_loop.control_input(PLANT, ref.x0[0], x1, x2, f, fd, fd, model, gains, ts)
        c0 = min(max(plant.instantaneous_stiffness()[0], lo), hi)
        expected.append(1.0 - ts * c0 * gains.gain(model.vertex_weights([c0]))[0, 0])
        x0 += u * ts
        f = plant.step(x0, ts)[0]
        ref.step(x0, ts)
        errors.append(f - fd)
    e = np.array(errors)
    linear = (np.abs(e[:-1]) < 1e-3) & (np.abs(e[:-1]) > 1e-6)
    assert linear.sum() > 50
    ratio = e[1:][linear] / e[:-1][linear]
    # achieved: ratio 0.9135 against 0.9136, deviation <= 4e-5 (bound 25x); half the
    # gain gives 0.957, no feedback 1
    assert np.max(np.abs(ratio - np.array(expected[1:])[linear])) < 1e-3


@pytest.mark.parametrize(("case", "achieved"), [("params-20", 1.108e-2), ("observer-20", 1.957e-3)])
def test_robustness_cases_stay_stable(model, gains, case, achieved):
    """Largest error [N] of a deterministic run, pinned within -20 %/+25 % of the achieved
    value: the perturbation is applied (a 10 % perturbation halves the error) and stays
    bounded; without feedback params-20 reaches 0.127 N and observer-20 0.024 N."""
    run = closed_loop.simulate(PLANT, model, gains, case)
    assert run.stable
    assert 0.8 * achieved < run.metrics["max_error_N"] < 1.25 * achieved


def test_delay_case_is_two_steps_of_delay(model, gains):
    """The liver's branches are slow (b/k = 385 s and 3 h): 2 ms of delay on x1, x2 hardly
    matters (largest error 7.100e-4 N against 7.098e-4 N), but it is applied."""
    run = closed_loop.simulate(PLANT, model, gains, "delay-2ms")
    assert run.stable and run.metrics["max_error_N"] < 1.4e-3  # achieved 7.1e-4; bound 2x
    same = closed_loop.simulate(PLANT, model, gains, "nominal", delay_steps=2)
    assert np.array_equal(run.force, same.force)
    nominal = closed_loop.simulate(PLANT, model, gains, "nominal")
    assert not np.array_equal(run.force, nominal.force)
    undelayed = closed_loop.simulate(PLANT, model, gains, "nominal", delay_steps=0)
    assert np.array_equal(nominal.force, undelayed.force)


def _loop(model, gains, duration, peak=0.5):
    """The nominal loop written out: plant and reference model stepped side by side, the
    reference's current virtual points fed back, no delay; stops once |F - F_d| >= 10 peak."""
    ts = qlpv.TS
    t = ts * np.arange(int(round(duration / ts)) + 1)
    fd = closed_loop.desired_force(t, peak)
    plant, ref = Elements(PLANT.network()), Elements(PLANT.network())
    force, depth = np.zeros(t.size), np.zeros(t.size)
    x0, x1, x2 = 0.0, 0.0, 0.0
    for k in range(t.size - 1):
        u = closed_loop.control_input(PLANT, x0, x1, x2, force[k], fd[k], fd[k + 1], model, gains)
        x0 += u * ts
        force[k + 1], depth[k + 1] = plant.step(x0, ts)[0], x0
        ref.step(x0, ts)
        x1, x2 = x0 - ref.d[:, 0]
        if abs(force[k + 1] - fd[k + 1]) >= 10 * peak:
            return t, fd, force[: k + 2], depth[: k + 2]
    return t, fd, force, depth


def test_nominal_run_is_the_loop_written_out(model, gains):
    t, fd, force, depth = _loop(model, gains, 1.0, peak=0.3)
    run = closed_loop.simulate(PLANT, model, gains, duration=1.0, peak=0.3)  # default case
    assert run.case == "nominal" and run.stable
    assert np.array_equal(run.t, t) and np.array_equal(run.f_desired, fd)
    assert np.array_equal(run.force, force) and np.array_equal(run.depth, depth)
    assert closed_loop.simulate(PLANT, model, gains).t[-1] == 5.0  # default duration [s]


def test_an_unstable_loop_is_reported_and_cut(model, gains):
    """Gains 200x too large: the error oscillates and grows; the run stops at the first
    sample off by 10 x peak (NaN from there) and reports only that it is unstable."""
    wild = pdc.PDC(200 * gains.gains, gains.P, 1.0, None, 0.0, "too large")
    run = closed_loop.simulate(PLANT, model, wild, "nominal", duration=1.0)
    assert run.stable is False and run.metrics == {"stable": False}
    _, _, force, _ = _loop(model, wild, 1.0)
    cut = force.size - 1  # the first sample with |F - F_d| >= 5 N
    assert np.array_equal(run.force[:cut], force[:cut]) and np.all(np.isnan(run.force[cut:]))


def test_delay_margin_is_the_largest_stable_delay():
    """Table 6.3 sample 12 (fast branches, b/k 51 ms and 0.41 s): stable with its margin of
    reference-state delay, unstable one step more."""
    tissue = library.get("phase2-12").model_params()
    m = tp.transform(qlpv.force_error_system, [qlpv.c0_domain(tissue, 4e-3)])
    g = pdc.design([(S[:, :1], S[:, 1:]) for S in m.vertices()])
    margin = closed_loop.delay_margin(tissue, m, g)
    assert 2 < margin < 200  # achieved 171 ms; the thesis tolerates 2 ms
    # the bisection ends on the margin from another upper limit too (this one's last
    # bracket is (170, 172))
    assert closed_loop.delay_margin(tissue, m, g, max_ms=172) == margin
    assert closed_loop.simulate(tissue, m, g, delay_steps=margin).stable
    assert not closed_loop.simulate(tissue, m, g, delay_steps=margin + 1).stable


def test_unknown_case_is_refused(model, gains):
    known = r"\(known: nominal, params-20, observer-20, delay-2ms\)"
    with pytest.raises(ParameterError, match=f"unknown case 'params-30' {known}") as info:
        closed_loop.simulate(PLANT, model, gains, "params-30")
    assert info.value.field == "case"


def test_desired_force_is_grasp_hold_release():
    t = np.array([0.0, 0.5, 1.0, 2.0, 3.0, 3.5, 4.0, 4.5, 5.0])
    assert np.array_equal(
        closed_loop.desired_force(t, 0.5), [0.0, 0.25, 0.5, 0.5, 0.5, 0.25, 0.0, 0.0, 0.0]
    )
    assert closed_loop.desired_force(np.array([2.0]))[0] == 0.5  # default peak [N]


def test_metrics_of_a_known_error():
    """1 mN everywhere, 0.1 N once inside the spike window after t = 1 s, 6 mN once outside."""
    t = np.round(np.arange(5001) * 1e-3, 9)
    force = np.full(t.size, 1e-3)
    force[1010], force[2000], force[2500] = 0.1, 6e-3, 5e-3  # 5 mN counts as within
    m = closed_loop.metrics(closed_loop.Run("x", t, np.zeros(t.size), force, t, True))
    calm = t.size - 4 * 50  # 50 samples after each of the 4 corners
    assert m["stable"] and m["max_error_N"] == 0.1 and m["max_error_without_spikes_N"] == 6e-3
    assert m["within_5mN"] == pytest.approx((t.size - 2) / t.size, rel=1e-15)
    assert m["rms_error_N"] == pytest.approx(
        np.sqrt(((t.size - 3) * 1e-6 + 0.01 + 3.6e-5 + 2.5e-5) / t.size), rel=1e-12
    )
    assert m["rms_error_without_spikes_N"] == pytest.approx(
        np.sqrt(((calm - 2) * 1e-6 + 3.6e-5 + 2.5e-5) / calm), rel=1e-12
    )
    assert m["spikes"] == "samples within 50 ms after t = (0.0, 1.0, 3.0, 4.0) s"


def test_cli_control_json(capsys):
    assert main(["control", "--case", "nominal", "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["tp_exactness"] <= 1e-9
    assert report["max_closed_loop_spectral_radius_on_grid"] < 1.0
    assert report["cases"]["nominal"]["within_5mN"] >= 0.98
    assert "delay_margin_ms" in report


def test_cli_control_refuses_a_linear_tissue(capsys):
    assert main(["control", "--tissue", "beef-liver-linear"]) == 2
    assert "nonlinear-wiechert" in capsys.readouterr().err


@pytest.mark.parametrize("arm", ["psm", "mocap"])
def test_controller_holds_the_force_on_the_mujoco_tissue(model, gains, arm):
    """The chapter 5 controller on the quasi-static MuJoCo tissue: the force within 5 mN
    at >= 98 % of the hold samples (the issue's bound), with the PSM's F/T sensor or the
    kinematic indenter's tissue reaction fed back. Achieved 100 % for both; largest
    hold error 2.1e-7 N (PSM) and 6.6e-9 N (kinematic), mean 5e-8 and 1.3e-8 of the
    desired force."""
    from tissuesim.control.in_scene import control_in_scene
    from tissuesim.indenters import Indenter
    from tissuesim.scene import SceneSpec
    from tissuesim.tissue import GridSpec

    specific = library.get("beef-liver-nonlinear-specific").specific_params()
    spec = SceneSpec(arm=arm, indenter=Indenter("flat", 0.03), grid=GridSpec(6, 6, 0.02 / 6))
    run = control_in_scene(spec, specific, model, gains)
    assert run.stable
    assert run.metrics["hold_within_5mN"] >= 0.98
    assert run.metrics["steady_error_at_hold_fraction"] <= 1e-6
