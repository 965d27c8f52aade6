"""Grasp-hold-release force control of the MuJoCo tissue (thesis chapter 5 in the scene).

The controller is :class:`~tissuesim.drivers.force_control.ForceControlDriver`;
this runs it in a :class:`~tissuesim.session.Session` and scores it like the
lumped closed loop (:func:`tissuesim.control.closed_loop.metrics`).
"""

import numpy as np

from tissuesim.arm import MOCAP
from tissuesim.arm import load as load_arm
from tissuesim.control.closed_loop import Run, desired_force, metrics
from tissuesim.control.pdc import PDC
from tissuesim.control.tp import TPModel
from tissuesim.drivers.force_control import FILTER_TAU, MAX_RATE, ForceControlDriver
from tissuesim.errors import ParameterError
from tissuesim.rheology import NonlinearWiechert
from tissuesim.scene import SceneSpec
from tissuesim.session import Session

HOLD = (1.5, 3.0)
"""[s] the hold samples scored for the steady error (the desired force is flat there)."""


def control_in_scene(
    spec: SceneSpec,
    specific: NonlinearWiechert,
    tp: TPModel,
    pdc: PDC,
    duration: float = 5.0,
    peak: float = 0.5,
    filter_tau: float = FILTER_TAU,
    max_rate: float = MAX_RATE,
) -> Run:
    """Grasp-hold-release force control of the MuJoCo tissue; ``spec.arm`` mocap or psm."""
    if spec.arm != MOCAP and not load_arm(spec.arm).rcm:
        raise ParameterError("arm", f"force control in the scene drives {MOCAP!r} or an RCM arm")
    session = Session(SceneSpec(**{**vars(spec), "clearance": 0.0}), specific)
    ts = session.timestep
    t = ts * np.arange(int(round(duration / ts)) + 1)
    driver = ForceControlDriver(t, desired_force(t, peak), specific, tp, pdc, filter_tau, max_rate)
    measured = "arm_force_N" if spec.arm != MOCAP else "force_N"
    rec = session.run(driver)
    force = rec[measured]
    stable = bool(np.all(np.abs(force - rec["force_desired_N"]) <= 10 * peak))
    run = Run(f"scene-{spec.arm}", rec.t, rec["force_desired_N"], force, rec["depth_m"], stable)
    run.metrics = metrics(run)
    if stable:
        hold = (rec.t >= HOLD[0]) & (rec.t <= HOLD[1])
        err = np.abs(force[hold] - rec["force_desired_N"][hold])
        run.metrics["steady_error_at_hold_fraction"] = float(np.mean(err) / peak)
        run.metrics["hold_within_5mN"] = float(np.mean(err <= 5e-3))
    return run
