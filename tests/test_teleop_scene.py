"""Teleoperation with the MuJoCo PSM on the MuJoCo tissue, and the CRTK interface."""

from dataclasses import replace

import numpy as np
import pytest

from tissuesim import library
from tissuesim.drivers.teleop import CRTKDriver
from tissuesim.errors import KinematicsError
from tissuesim.session import Session
from tissuesim.teleop.device import MTM_FORCE_RESOLUTION
from tissuesim.teleop.experiment import Setup, run_scene, scene_spec
from tissuesim.teleop.operator import Intent
from tissuesim.teleop.slave import SENSOR_RESOLUTION
from tissuesim.teleop.stability import assess, hold_window

BREAST = library.get("phase2-15-chicken-breast").model_params()  # Table 6.3, sample 15
LIVER = library.get("beef-liver-nonlinear").model_params()  # Table 4.4
NODES = 8


@pytest.fixture(scope="module")
def direct():
    setup = Setup(BREAST, "direct", duration=4.0)  # press, 2 s hold, release
    loop, rec = run_scene(setup, NODES)
    return setup, loop, rec


def test_without_delay_the_master_feels_the_scaled_ft_force_within_the_device_resolution(direct):
    setup, loop, rec = direct
    s, fs = loop.trace.series, setup.scaling.force_scale
    hold = hold_window(loop.trace, setup.dt)
    assert hold.size > 500
    ft = rec["arm_force_N"]  # the F/T sensor (tared), sample k = after physics step k
    felt = s["master_force_N"]
    # rendered in tick k from the measurement after step k - 1 (no channel delay)
    err = np.abs(felt[hold] - fs * ft[hold - 1])
    bound = MTM_FORCE_RESOLUTION / 2 + fs * SENSOR_RESOLUTION / 2  # device + sensor quanta
    assert err.max() <= bound + 1e-12  # achieved 0.0624 N: the chain's worst rounding
    assert err.max() <= MTM_FORCE_RESOLUTION  # within the device's resolution
    assert ft[hold].min() > 0.3  # [N] a real press (achieved 0.33 N, x10 at the master)


def test_without_delay_the_slave_tracks_the_scaled_master(direct):
    setup, loop, rec = direct
    s = loop.trace.series
    target = s["slave_target_m"]  # master travel / depth scale, sent in tick k
    depth = rec["depth_m"]  # the PSM's contact point after step k
    hold = hold_window(loop.trace, setup.dt)
    assert np.max(np.abs(depth[hold] - target[hold])) <= 5e-6  # [m] achieved 5.0e-7
    touch = s["slave_force_N"] > 0
    assert np.max(np.abs(depth[touch] - target[touch])) <= 3e-5  # [m] achieved 7.6e-6 moving


def test_the_lumped_slave_stands_for_the_psm(direct):
    """The lumped slave (the shaft axis on one element) against the PSM on the grid, on the
    same palpation: what a delay sweep on the lumped path claims holds on the PSM."""
    setup, loop, _ = direct
    _, lumped = setup.run()
    n = min(lumped.t.size, loop.trace.t.size)
    psm, lump = loop.trace.series, lumped.series
    assert np.max(np.abs(psm["slave_depth_m"][:n] - lump["slave_depth_m"][:n])) <= 1e-5  # 5.6e-6
    assert np.max(np.abs(psm["slave_force_N"][:n] - lump["slave_force_N"][:n])) <= 0.01  # 1 quantum


def test_on_the_psm_direct_feedback_bounces_where_the_lumped_sweep_says_and_tdpa_does_not():
    intent = Intent("depth", 0.135, 0.12, hold=1.5)
    setup = Setup(LIVER, "direct", intent=intent, duration=3.0).with_delay(0.02)
    loop, _ = run_scene(setup, NODES)
    r = assess(loop)
    assert not r.stable and not r.passive  # the tool leaves the tissue and hits it again
    loop, _ = run_scene(replace(setup, architecture="passive"), NODES)
    r = assess(loop)
    assert r.passive and r.stable and loop.trace.network_energy.min() >= -1e-15


def test_the_cartesian_mode_moves_the_slave_sideways_scaled_down():
    intent = Intent("depth", 0.135, 0.12, hold=0.5, lateral=(0.015, -0.006))
    setup = Setup(BREAST, "direct", intent=intent, duration=2.0)
    setup = replace(setup, device=replace(setup.device, mode="cartesian"))
    loop, rec = run_scene(setup, NODES)
    hold = hold_window(loop.trace, setup.dt)
    x, y = rec["tip_x_m"][hold], rec["tip_y_m"][hold]
    assert np.mean(x) == pytest.approx(0.015 / 30, abs=2e-5)  # [m] achieved 5e-7
    assert np.mean(y) == pytest.approx(-0.006 / 30, abs=2e-5)
    assert np.mean(rec["arm_force_N"][hold]) > 0.3  # still pressing


# ------------------------------------------------------------------------- CRTK
@pytest.fixture
def session():
    """A fresh scene (a session runs once: its tissue keeps its clock and state)."""
    spec, specific = scene_spec(Setup(LIVER), NODES)
    return Session(spec, specific)


def _run(session, seconds, controller):
    t = np.arange(int(round(seconds / 1e-3)) + 1) * 1e-3
    driver = CRTKDriver(t, controller)
    return driver, session.run(driver)


def test_crtk_queries_agree_with_the_kinematics(session):
    seen = {}

    def controller(psm, k):
        if k == 1:
            js = psm.measured_js()
            seen["cp"], seen["fk"] = psm.measured_cp(), psm.arm.fk(js.position)
            seen["names"] = js.name

    _run(session, 0.01, controller)
    # MuJoCo's site against Pinocchio's forward kinematics: two paths to the contact point
    assert np.allclose(seen["cp"], seen["fk"], atol=1e-9)
    assert seen["names"] == (
        "outer_yaw",
        "outer_pitch",
        "insertion",
        "tool_roll",
        "wrist_pitch",
        "wrist_yaw",
    )


def test_servo_cp_presses_and_measured_cf_is_the_tissue_force(session):
    log = []

    def controller(psm, k):
        if k == 1:
            log.append(psm.measured_cp()[:3, 3].copy())
        p = log[0] + np.array([0.0, 0.0, -min(k * 5e-6, 2.5e-3)])  # from 0.5 mm above to 2 mm in
        psm.servo_cp(p)
        if k == 1000:
            log.append(
                (
                    psm.measured_cp()[:3, 3].copy(),
                    psm.measured_cf().copy(),
                    psm.session.tissue.reaction,
                )
            )

    _run(session, 1.0, controller)
    p, wrench, reaction = log[1]
    assert p[2] == pytest.approx(log[0][2] - 2.5e-3, abs=2e-6)  # [m] achieved 1.2e-7
    assert wrench[2] == pytest.approx(reaction, rel=2e-4)  # achieved 2e-5: the F/T sees it
    assert np.all(np.abs(wrench[:2]) < 0.01 * wrench[2])  # no friction: normal force only


def test_servo_cf_presses_with_the_commanded_force(session):
    out = {}

    def controller(psm, k):
        if k == 1:
            out["p0"] = psm.measured_cp()[:3, 3].copy()
        if k <= 300:  # down to 2 mm into the tissue in position
            psm.servo_cp(out["p0"] + np.array([0.0, 0.0, -min(k * 1e-5, 2.5e-3)]))
        else:  # then the tool pushes down with 0.5 N (the servos' damping slows it)
            psm.servo_cf([0.0, 0.0, -0.5, 0.0, 0.0, 0.0])
        out["cf"] = psm.measured_cf()

    _run(session, 3.0, controller)
    assert out["cf"][2] == pytest.approx(0.5, rel=0.03)  # achieved 1.7 % (creep, damping)


def test_servo_jp_refuses_joints_outside_their_limits(session):
    errors = []

    def controller(psm, k):
        if k == 1:
            q = psm.setpoint_js().position.copy()
            q[2] = 0.3  # beyond the insertion's 0.24 m
            try:
                psm.servo_jp(q)
            except KinematicsError as exc:
                errors.append(str(exc))

    _run(session, 0.005, controller)
    assert errors and "outside its limits" in errors[0]
