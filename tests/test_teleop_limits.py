"""The slave's guard (tissuesim.teleop.limits): whatever a master asks, the slave's target
stays in the workspace box, above the measured depth, and goes no deeper once the force
reaches what the operator can feel; every cut is counted."""

import math

import numpy as np
import pytest

from tissuesim import library
from tissuesim.errors import ParameterError
from tissuesim.teleop.experiment import Setup
from tissuesim.teleop.limits import WORKSPACE_BOX, Guard, SlaveLimits
from tissuesim.teleop.operator import Intent
from tissuesim.teleop.slave import LumpedSlave

BREAST = library.get("phase2-15-chicken-breast")


def test_a_target_is_cut_to_the_depth_the_speed_the_box_and_the_felt_force_each_counted():
    dt = 1e-3
    g = Guard(SlaveLimits(depth=4e-3, force=5.0, speed=0.05))
    assert g.target(2.01e-3, 0.0, 0.0, g.cap(2e-3, 0.0, dt)) == (2.01e-3, 0.0, 0.0)  # inside
    # deeper than the command by at most 50 mm/s x 1 ms, far from the limit
    assert g.target(3e-3, 0.0, 0.0, g.cap(2e-3, 0.0, dt))[0] == pytest.approx(2.05e-3)
    assert g.counts == {"speed_limited": 1}
    # slowing down over the last 1 mm: 0.25 mm before the limit, a quarter of the step
    assert g.target(5e-3, 0, 0, g.cap(3.75e-3, 0.0, dt))[0] == pytest.approx(3.7625e-3)
    assert g.counts["depth_limited"] == 1
    assert g.target(9e-3, 0.0, 0.0, g.cap(4e-3, 0.0, dt))[0] == 4e-3  # never beyond it
    # at the felt-force limit the target goes no deeper than the command
    assert g.target(3.01e-3, 0.0, 0.0, g.cap(3e-3, 5.0, dt))[0] == 3e-3
    assert g.counts["force_limited"] == 1
    d, x, y = g.target(-1.0, 0.2, -0.2, g.cap(0.0, 0.0, dt))  # far above and beside the patch
    assert (d, x, y) == (-WORKSPACE_BOX[3], WORKSPACE_BOX[0], -WORKSPACE_BOX[1])
    assert g.counts["workspace_limited"] == 1
    assert g.deepest_asked == 9e-3
    assert g.held(5e-3, g.cap(3e-3, 6.0, dt)) == 3e-3 and g.counts["force_limited"] == 2


def test_the_arm_stops_at_the_limit_when_the_master_jumps_far_beyond_it():
    """The master jumping to 1 m deep: the target approaches the 4 mm at 50 mm/s, slowing
    down over the last 1 mm, and the slave's servo (the lumped PSM shaft) stops there;
    without the slowing down a stop from 50 mm/s runs on by 0.23 mm."""
    dt = 1e-3
    g = Guard(SlaveLimits(depth=4e-3))
    slave = LumpedSlave(BREAST.model_params(), dt, -5e-4)
    command, path, depth = -5e-4, [], []
    for _ in range(600):
        new = g.target(1.0, 0.0, 0.0, g.cap(command, slave.force, dt))[0]
        slave.command(new, (new - command) / dt)
        slave.step()
        command = new
        path.append(command)
        depth.append(slave.depth)
    steps = np.diff(path)
    assert path[-1] == 4e-3 and np.all(steps >= 0) and steps.max() <= 0.05e-3 + 1e-15
    assert max(depth) <= 4e-3 + 2e-5  # [m] achieved 4 mm + 15 um


def test_the_operator_model_pressing_too_far_is_held_at_the_measured_depth():
    """The lumped slave, the operator aiming 6 mm deep: the guard holds it at the 4 mm."""
    params = BREAST.model_params()
    travel = (5e-4 + 6e-3) * 30.0
    intent = Intent("depth", travel, 0.12, 0.5)
    setup = Setup(params, intent=intent, limits=SlaveLimits(depth=BREAST.validity.depth_m))
    loop, trace = setup.run()
    assert loop.guard.counts["depth_limited"] > 100
    assert trace["slave_target_m"].max() > 6e-3  # the master asked for 6 mm (6.2)
    assert trace["slave_command_m"].max() <= 4e-3  # the slave was sent 4
    assert trace["slave_depth_m"].max() <= 4e-3 + 2e-5  # [m] the servo overshoots by 6.9 um


def test_slave_limits_refuse_nonsense():
    with pytest.raises(ParameterError, match="depth"):
        SlaveLimits(depth=0.0)
    with pytest.raises(ParameterError, match="force"):
        SlaveLimits(force=math.nan)
    assert SlaveLimits().as_dict()["force_N"] is None  # no force limit: strict JSON null


def test_a_held_target_is_cut_too_when_no_packet_arrives():
    """Between packets an architecture holds its last target; a target held deeper than the
    slave is now allowed (the felt force reached, or faster than the speed limit) is cut
    like a new one."""
    setup = Setup(BREAST.model_params(), limits=SlaveLimits(depth=4e-3, force=0.3))
    for force, allowed in ((1.0, 1e-3), (0.0, 1e-3 + 0.05 * 1e-3)):
        loop = setup.loop()
        loop.forward.receive = lambda k: None  # nothing arrives: the target is the held one
        loop.arch.target, loop.arch.command = 3e-3, 1e-3
        command = loop.tick(1, 1e-3, force)[0]
        assert command == pytest.approx(allowed, abs=1e-15)
    assert loop.guard.counts == {"speed_limited": 1}
