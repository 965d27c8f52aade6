"""PSM-like arm: DH table vs Pinocchio vs MuJoCo, RCM, Jacobian, inverse kinematics."""

import subprocess
import sys
from pathlib import Path

import mujoco
import numpy as np
import pinocchio as pin
import pytest

from tissuesim import arm as arms
from tissuesim.arm import psm
from tissuesim.errors import KinematicsError, UnreachableError

ROOT = Path(__file__).resolve().parent.parent


def dh_fk(q: np.ndarray) -> list[np.ndarray]:
    """Frames 1..6 of the dVRK modified-DH table (docs/psm.md), written out independently."""
    table = [  # alpha, a, theta, d, offset, prismatic
        (np.pi / 2, 0, 0, 0, np.pi / 2, False),
        (-np.pi / 2, 0, 0, 0, -np.pi / 2, False),
        (np.pi / 2, 0, 0, 0, -0.4318, True),
        (0, 0, 0, 0.4162, 0, False),
        (-np.pi / 2, 0, 0, 0, -np.pi / 2, False),
        (-np.pi / 2, 0.0091, 0, 0, -np.pi / 2, False),
    ]
    T, frames = np.eye(4), []
    for (alpha, a, theta, d, offset, prismatic), qi in zip(table, q, strict=True):
        th, dd = (theta, d + qi + offset) if prismatic else (theta + qi + offset, d)
        ca, sa, ct, st = np.cos(alpha), np.sin(alpha), np.cos(th), np.sin(th)
        # Craig: Rx(alpha) Tx(a) Rz(theta) Tz(d)
        A = np.array(
            [
                [ct, -st, 0, a],
                [st * ca, ct * ca, -sa, -sa * dd],
                [st * sa, ct * sa, ca, ca * dd],
                [0, 0, 0, 1],
            ]
        )
        T = T @ A
        frames.append(T)
    return frames


TIP = np.array([[0, -1, 0], [0, 0, 1], [-1, 0, 0]], dtype=float)  # dVRK tooltip-offset, docs/psm.md


@pytest.fixture(scope="module")
def psm_arm():
    return arms.load("psm")


@pytest.fixture(scope="module")
def random_q(psm_arm):
    rng = np.random.default_rng(4)
    return rng.uniform(psm_arm.lower, psm_arm.upper, size=(1000, psm_arm.nq))


def test_committed_files_equal_the_generator():
    proc = subprocess.run(
        [sys.executable, str(ROOT / "scripts" / "generate_psm.py"), "--check"],
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 0, proc.stderr


def test_joint_limits_are_the_published_ones(psm_arm):
    assert np.array_equal(psm_arm.lower, [-1.588, -0.925, 0.0, -4.538, -1.396, -1.396])
    assert np.array_equal(psm_arm.upper, [1.588, 0.925, 0.24, 4.538, 1.396, 1.396])
    assert list(psm_arm.model.names)[1:] == list(psm.JOINT_NAMES)


def test_pinocchio_equals_the_dh_table(psm_arm, random_q):
    worst = 0.0
    for q in random_q:
        T_dh = dh_fk(q)[-1]
        T = psm_arm.fk(q)
        worst = max(worst, np.max(np.abs(T[:3, 3] - T_dh[:3, 3])))
        assert np.allclose(T[:3, :3], T_dh[:3, :3] @ TIP, rtol=0, atol=1e-14)  # 1.2e-15
    assert worst <= 3e-15  # [m] round-off at 0.4 m (achieved 2.2e-16)


def test_mujoco_tip_site_equals_pinocchio(psm_arm, random_q):
    model = mujoco.MjModel.from_xml_string(arms.mjcf_text("psm"))
    data = mujoco.MjData(model)
    site = model.site("tool_tip").id
    worst = 0.0
    for q in random_q:
        data.qpos[:] = q
        mujoco.mj_kinematics(model, data)
        T = psm_arm.fk(q)
        worst = max(worst, np.max(np.abs(data.site_xpos[site] - T[:3, 3])))
        assert np.allclose(data.site_xmat[site].reshape(3, 3), T[:3, :3], rtol=0, atol=1e-14)
    assert worst <= 5e-15  # [m] achieved 3.6e-16 (rotation 1.2e-15)


def test_shaft_passes_through_the_rcm(psm_arm, random_q):
    """The insertion and tool-roll axes of both shipped models (MuJoCo and Pinocchio)
    lie on one line through the remote centre of motion, the base origin."""
    model = mujoco.MjModel.from_xml_string(arms.mjcf_text("psm"))
    data = mujoco.MjData(model)
    joints = [model.joint(name).id for name in ("insertion", "tool_roll")]
    pin_joints = [psm_arm.model.getJointId(name) for name in ("insertion", "tool_roll")]
    worst = 0.0
    for q in random_q:
        data.qpos[:] = q
        mujoco.mj_kinematics(model, data)
        rcm = data.site_xpos[model.site("rcm").id]
        lines = [(data.xanchor[j] - rcm, data.xaxis[j]) for j in joints]
        pin.forwardKinematics(psm_arm.model, psm_arm.data, np.asarray(q))
        lines += [
            (psm_arm.data.oMi[j].translation, psm_arm.data.oMi[j].rotation[:, 2])
            for j in pin_joints
        ]
        for p, u in lines:  # distance of the RCM to the axis through p along u
            worst = max(worst, np.linalg.norm(p - (p @ u) * u))
    assert worst <= 1e-14  # [m] achieved 9.6e-16


def test_jacobian_equals_finite_differences(psm_arm, random_q):
    for q in random_q[:50]:
        q = np.clip(q, psm_arm.lower + 1e-6, psm_arm.upper - 1e-6)
        J = psm_arm.jacobian(q)
        fd = np.empty((3, psm_arm.nq))
        for i in range(psm_arm.nq):
            e = np.zeros(psm_arm.nq)
            e[i] = 1e-7
            fd[:, i] = (psm_arm.fk(q + e)[:3, 3] - psm_arm.fk(q - e)[:3, 3]) / 2e-7
        # central difference, step 1e-7: round-off ~1e-16 m / 1e-7 (achieved 4.3e-10)
        assert np.max(np.abs(J[:3] - fd)) <= 5e-9


def test_ik_reaches_reachable_targets_within_limits(psm_arm):
    rng = np.random.default_rng(11)
    for _ in range(100):
        target = psm_arm.fk(rng.uniform(psm_arm.lower, psm_arm.upper))[:3, 3]
        q = psm_arm.ik(target)
        assert np.all(q >= psm_arm.lower) and np.all(q <= psm_arm.upper)
        # ik's tolerance is 1e-9 m per axis: sqrt(3) 1e-9 in norm (achieved 1.0e-9)
        assert np.linalg.norm(psm_arm.fk(q)[:3, 3] - target) <= 1.8e-9


@pytest.mark.parametrize("target", [(0.0, 0.0, -0.5), (0.3, 0.0, 0.0), (0.0, 0.0, 0.3)])
def test_ik_refuses_unreachable_targets(psm_arm, target):
    with pytest.raises(UnreachableError, match="cannot reach"):
        psm_arm.ik(target, restarts=3)


def test_limit_violations_are_refused(psm_arm):
    with pytest.raises(KinematicsError, match="insertion"):
        psm_arm.fk([0, 0, 0.3, 0, 0, 0])
    with pytest.raises(KinematicsError, match="6 joints"):
        psm_arm.fk([0, 0, 0.1])


def test_palpation_moves_only_along_the_shaft(psm_arm):
    p_surface = np.array([0.01, -0.005, -0.09])
    depth = np.linspace(-0.003, 0.004, 50)
    plan = psm_arm.plan_palpation(p_surface, np.linspace(0, 1, 50), depth)
    u = p_surface / np.linalg.norm(p_surface)
    # yaw, pitch fixed (achieved 2.4e-16 rad); wrist straight (exactly 0)
    assert np.allclose(plan.q[:, [0, 1]], plan.q[0, [0, 1]], rtol=0, atol=1e-14)
    assert np.all(plan.q[:, 3:] == 0.0)
    # insertion = depth [m] (achieved 4.3e-14)
    assert np.allclose(np.diff(plan.q[:, 2]), np.diff(depth), rtol=0, atol=5e-13)
    for q, p in zip(plan.q, plan.p_tcp_base, strict=True):
        assert np.linalg.norm(psm_arm.fk(q)[:3, 3] - p) <= 5e-12  # achieved 4.3e-13
        assert np.linalg.norm(p - (p @ u) * u) <= 1e-15  # on the line through the RCM (2.8e-17)


@pytest.mark.parametrize("name", ["psm", "ur5"])
def test_a_path_that_holds_and_returns_is_followed_at_every_sample(name):
    """Held points are planned once: every sample still reaches its point, a hold keeps
    its joints, and a point met again after a move (a cycle) is reached again."""
    a = arms.load(name)
    p0 = a.fk(a.home)[:3, 3]
    down = np.linspace(0.0, 0.004, 40)
    depth = np.concatenate([down, np.full(300, 0.004), down[::-1], np.zeros(50), down])
    path = p0 - depth[:, None] * np.array([0.0, 0.0, 1.0])
    plan = a.plan_path(np.arange(len(depth)) * 1e-3, path, a.home)
    for q, p in zip(plan.q, path, strict=True):
        assert np.linalg.norm(a.fk(q)[:3, 3] - p) <= 1e-7  # the plan's own bound
    assert np.all(plan.q[40:340] == plan.q[40])  # the hold: one solution
    assert np.array_equal(plan.p_tcp_base, path) and len(plan.q) == len(path)


@pytest.mark.parametrize("name", ["ur5", "panda"])
def test_lab_arms_mujoco_equals_pinocchio(name):
    a = arms.load(name)
    model = mujoco.MjModel.from_xml_string(arms.mjcf_text(name))
    data = mujoco.MjData(model)
    site = model.site("tool_tip").id
    rng = np.random.default_rng(2)
    for q in rng.uniform(a.lower, a.upper, size=(200, a.nq)):
        data.qpos[:] = q
        mujoco.mj_kinematics(model, data)
        # [m] achieved 7.8e-16 (ur5), 6.7e-16 (panda)
        assert np.max(np.abs(data.site_xpos[site] - a.fk(q, a.tip_frame)[:3, 3])) <= 1e-14
    # position-and-orientation IK of a reachable pose: within ik's tolerance, 1e-9 per
    # component (achieved 1.8e-11 m and 4.0e-12 in the rotation matrix for the ur5)
    q_goal = a.home + rng.uniform(-0.3, 0.3, a.nq)
    T = a.fk(q_goal)
    q = a.ik(T[:3, 3], R_target_base=T[:3, :3])
    assert np.linalg.norm(a.fk(q)[:3, 3] - T[:3, 3]) <= 1.8e-9
    assert np.allclose(a.fk(q)[:3, :3], T[:3, :3], rtol=0, atol=2e-9)
