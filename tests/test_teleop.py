"""Teleoperation on the lumped slave: device, clutch, channel, operator, the three
architectures and the delay sweep (thesis chapter 6; docs/teleop.md)."""

import math
from dataclasses import replace

import numpy as np
import pytest

from tissuesim import library
from tissuesim.errors import ParameterError
from tissuesim.teleop.channel import Channel, ChannelSpec, channel_pair
from tissuesim.teleop.contact import ContactElement
from tissuesim.teleop.device import Device, DeviceSpec
from tissuesim.teleop.experiment import CLEARANCE, Setup
from tissuesim.teleop.operator import Intent
from tissuesim.teleop.polytopic import PolytopicModel
from tissuesim.teleop.scaling import STUDY_DEPTH, Clutch, Scaling
from tissuesim.teleop.stability import SWEEP_DELAYS, assess, delay_sweep, margin

LIVER = library.get("beef-liver-nonlinear").model_params()  # Table 4.4
BREAST = library.get("phase2-15-chicken-breast").model_params()  # Table 6.3, sample 15


# ------------------------------------------------------------------------ device
def test_the_device_renders_within_half_its_resolution_and_saturates_at_its_limit():
    dev = Device(DeviceSpec())
    for request in np.linspace(0.0, 49.9, 997):
        push, _, _ = dev.render(float(request))
        assert abs(push - request) <= 0.05 + 1e-12  # half of 0.1 N
        assert abs(push / 0.1 - round(push / 0.1)) < 1e-9  # on the 0.1 N grid
    assert dev.render(80.0)[0] == 50.0 and dev.saturated == 1
    cart = Device(DeviceSpec(mode="cartesian", force_resolution=0.0))
    f = np.array(cart.render(40.0, 40.0, 0.0))
    assert np.linalg.norm(f) == pytest.approx(50.0) and f[0] == pytest.approx(f[1])
    assert Device(DeviceSpec()).render(3.0, 4.0, 5.0)[1:] == (0.0, 0.0)  # 1-DoF: no side force


def test_device_and_scaling_refuse_impossible_values():
    with pytest.raises(ParameterError, match="force_limit"):
        DeviceSpec(force_limit=0.0)
    with pytest.raises(ParameterError, match="mode"):
        DeviceSpec(mode="6dof")
    with pytest.raises(ParameterError, match="depth_scale"):
        Scaling(depth_scale=math.nan)
    with pytest.raises(ParameterError, match="loss"):
        ChannelSpec(loss=1.0)


def test_the_clutch_holds_the_slave_and_releases_without_a_jump():
    clutch = Clutch(Scaling(30.0, 10.0), start=(-5e-4, 0.0, 0.0))
    assert clutch.target(0.03)[0] == pytest.approx(-5e-4 + 1e-3)
    clutch.engage(0.03)
    assert clutch.target(0.12)[0] == pytest.approx(5e-4)  # the handle moves, the slave does not
    clutch.release(0.12)
    assert clutch.target(0.12)[0] == pytest.approx(5e-4)  # no jump on release
    assert clutch.target(0.15)[0] == pytest.approx(5e-4 + 1e-3)  # coupled again, scaled


# ----------------------------------------------------------------------- channel
def test_a_constant_delay_delivers_every_packet_exactly_that_late():
    ch = Channel(ChannelSpec(delay=0.05), 1e-3, np.random.default_rng(0))
    got = []
    for k in range(200):
        ch.send(k, k)
        got.append(ch.receive(k))
    assert got[:50] == [None] * 50 and got[50:] == list(range(150))
    assert ch.stale == 0 and ch.lost == 0


def test_jitter_reorders_packets_and_the_receiver_never_goes_back():
    ch = Channel(ChannelSpec(delay=0.01, jitter=0.02, loss=0.2), 1e-3, np.random.default_rng(3))
    last, used = -1, 0
    for k in range(5000):
        ch.send(k, k)
        p = ch.receive(k)
        if p is not None:
            assert p > last  # only newer packets are used
            last, used = p, used + 1
    assert ch.stale > 0
    assert ch.lost + used + ch.stale + ch.in_flight() == ch.sent  # every packet accounted
    # loss is Bernoulli(0.2): 5000 draws, 4 standard deviations
    assert abs(ch.lost / ch.sent - 0.2) <= 4 * math.sqrt(0.2 * 0.8 / ch.sent)


def test_the_channels_are_seeded():
    spec = ChannelSpec(delay=0.0, jitter=0.01, loss=0.1)

    def run(seed):
        f, b = channel_pair(spec, spec, 1e-3, seed)
        out = []
        for k in range(300):
            f.send(k, k)
            b.send(k, -k)
            out.append((f.receive(k), b.receive(k)))
        return out

    assert run(7) == run(7) and run(7) != run(8)


# ---------------------------------------------------------------------- operator
def test_the_operator_presses_to_its_depth_and_to_its_force():
    setup = Setup(BREAST)
    loop, trace = setup.run()
    travel, phase = trace["master_travel_m"], trace["phase"]
    target = (CLEARANCE + STUDY_DEPTH) * setup.scaling.depth_scale
    start_hold = int(np.argmax(phase == 1))
    assert travel[start_hold - 1] == pytest.approx(target, abs=2e-4)  # achieved 1e-4 m
    assert phase[-1] == 4  # done: pressed, held, released, rested
    force = replace(setup, intent=Intent("force", target=3.0, speed=0.1, hold=0.5))
    loop, trace = force.run()
    felt = trace["master_force_N"]
    start_hold = int(np.argmax(trace["phase"] == 1))
    assert 3.0 - 1e-9 <= felt[start_hold] <= 3.1 + 1e-9  # the device's 0.1 N steps
    assert felt[:start_hold].max() < 3.0 - 1e-9


# --------------------------------------------------------------- the delay sweep
@pytest.fixture(scope="module")
def sweeps():
    """Direct, passive and model-mediated feedback on the liver set (Table 4.4), one-way
    delays 0-500 ms, lumped slave."""
    return {arch: delay_sweep(Setup(LIVER, arch)) for arch in ("direct", "passive", "model")}


def test_direct_feedback_goes_unstable_with_delay_and_loses_passivity_first(sweeps):
    direct = sweeps["direct"]
    assert direct[0].stable and direct[0].passive  # no delay: stable and passive
    assert not direct[-1].stable  # 500 ms: it bounces
    bad = [r.delay for r in direct if not r.stable]
    assert bad and all(not r.stable for r in direct if r.delay >= bad[0])  # and stays so
    assert direct[-1].swing > 1.0  # the tool leaves the tissue and comes back (achieved 3.26)
    lost = [r.delay for r in direct if not r.passive]
    assert lost[0] < bad[0]  # passivity goes first (1 ms vs 10 ms on the sweep's grid)
    m = margin(Setup(LIVER, "direct"), upto=0.02)
    assert m.first_bad is not None and m.first_bad - m.last_ok <= 0.001 + 1e-9
    assert 0.002 <= m.first_bad <= 0.02  # measured: stable at 7 ms, unstable from 8 ms


def test_the_passivity_controller_keeps_the_energy_bounded_at_every_delay(sweeps):
    zero = sweeps["direct"][0]
    for r in sweeps["passive"]:
        assert r.passive, r.delay  # the network never generated energy (exactly, by design)
        assert r.min_network_energy >= -1e-15
        assert r.swing <= 0.5, r.delay  # the slave holds: no bounce (achieved <= 0.049)
        assert r.peak_force <= 1.2 * zero.peak_force, r.delay  # achieved 1.08 at 1 ms


def test_model_mediated_feedback_stays_stable_at_every_delay(sweeps):
    for r in sweeps["model"]:
        assert r.stable, r.delay
        # the model is the tissue's own set: what is felt is what the slave meets
        assert r.force_error_relative <= 0.01, r.delay  # achieved 1.5e-3 at 500 ms


def test_the_slave_updates_a_wrong_model(sweeps):
    """A local model 20 % too soft (the thesis's robustness case, section 5.3.2): the
    slave's estimate brings the felt force to the tissue's, at 200 ms delay."""
    setup = Setup(LIVER, "model", model=LIVER.scaled(0.8)).with_delay(0.2)
    fixed = assess(*replace(setup, update=False).run())
    loop, trace = setup.run()
    updated = assess(loop, trace)
    assert fixed.force_error_relative >= 0.08  # achieved 0.134
    assert updated.force_error_relative <= 0.5 * fixed.force_error_relative  # achieved 0.017
    assert loop.arch.scale == pytest.approx(1.25, rel=0.002)  # 1 / 0.8, achieved 1.24997
    assert updated.stable


def test_the_passivity_invariant_holds_under_jitter_and_loss():
    spec = ChannelSpec(delay=0.05, jitter=0.03, loss=0.1)
    loop, trace = Setup(LIVER, "passive", channel=spec).run()
    assert trace.network_energy.min() >= -1e-15
    assert loop.forward.stale > 0 and loop.forward.lost > 0


def test_without_delay_direct_feedback_is_passive_and_the_slave_follows(sweeps):
    r = sweeps["direct"][0]
    assert r.min_network_energy >= -1e-12 * r.operator_energy  # achieved 0.0
    assert r.tracking_error_max <= 2e-5  # [m] achieved 5.9e-6 (the shaft axis's servo)


def test_the_sweep_covers_the_humans_tolerance():
    assert SWEEP_DELAYS[0] == 0.0 and SWEEP_DELAYS[-1] == 0.5  # up to 500 ms (thesis s. 1.2)


# -------------------------------------------------------------------- renderers
@pytest.mark.parametrize("name", ["phase2-15-chicken-breast", "phase2-3", "beef-liver-nonlinear"])
def test_the_polytopic_model_renders_what_the_element_engine_computes(name):
    """Two paths to the force of a 1 s press to 4 mm held 2 s: the TP model's blended
    zero-order-hold vertices (Eq. 5.5) and the exponential Rosenbrock engine."""
    params = library.get(name).model_params()
    tp, engine = PolytopicModel(params), ContactElement(params)
    t = np.arange(0.0, 3.0, 1e-3)
    depth = np.interp(t, [0.0, 1.0, 3.0], [0.0, 4e-3, 4e-3])
    f_tp = np.array([tp.step(x, 1e-3 if i else 0.0) for i, x in enumerate(depth)])
    f_el = np.array([engine.step(x, 1e-3 if i else 0.0) for i, x in enumerate(depth)])
    assert np.max(np.abs(f_tp - f_el)) <= 0.01 * f_el.max()  # achieved 0.3 % (sample 3)


def test_a_run_without_a_hold_is_not_judged_and_its_swing_does_not_exist():
    """An external master that never touched: no hold, so ``stable`` is None and the swing
    NaN (it does not exist; inf would say a hold without force)."""

    class StillMaster:  # an external master (no phases) that never moves
        travel = rate = x = y = 0.0
        has_phases = False

        def step(self, push, fx=0.0, fy=0.0):
            pass

    loop = Setup(BREAST, duration=0.3).loop(StillMaster())
    from tissuesim.teleop.loop import run_lumped

    run_lumped(loop, BREAST, stop_when_done=False)
    r = assess(loop)
    assert r.stable is None and r.judged_s == 0.0
    assert math.isnan(r.swing) and math.isnan(r.chatter) and math.isnan(r.hold_force)
