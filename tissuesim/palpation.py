"""Palpation of the distributed tissue: press the indenter in at one point, record the forces.

The indenter starts ``clearance`` above the surface point, moves down to it at
the protocol's first rate, then follows the protocol's depth history
(``time_s = 0`` is the moment it reaches the surface). The kinematic indenter
(``mocap``) follows the depth exactly; an arm (``psm``, ``ur5``, ``panda``)
follows its plan through its joint servos
(:class:`~tissuesim.drivers.planned_arm.PlannedArmDriver`).

Three force read-outs, all recorded [N], positive when pressing: the tissue
reaction (the sum of the element forces, Eq. 4.17), the contact force on the
indenter, and the arm-side F/T sensor at the indenter's attachment (tared at
rest). With the quasi-static tissue (the default) the first two are one
force; at rest all three agree.

:class:`Palpation` is the run itself, on parameters the caller vouches for (specific, per
m^2); :class:`tissuesim.jobs.palpate.PalpationJob` is the checked job built from library
entries (what ``tissuesim palpate`` runs).
"""

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from tissuesim import scene as scenes
from tissuesim.drivers.kinematic import KinematicDriver
from tissuesim.drivers.path import ContactPath
from tissuesim.drivers.planned_arm import PlannedArmDriver
from tissuesim.errors import ProtocolError
from tissuesim.protocols import History
from tissuesim.rheology import ModelParams, Network
from tissuesim.session import Recording, Session


@dataclass(frozen=True)
class Palpation:
    """One palpation to run.

    Attributes:
        scene: arm, indenter, grid (``scene.grid`` must be set) and contact mode.
        tissue: specific (per m^2) parameters of the tissue model, or a per-node network.
        history: indentation depth [m] against time [s] from the surface.
        clearance: start height of the contact point above the surface [m] (the
            approach to the surface is not recorded).
        frames_every: keep node depths every this many samples (0: never).
        at: surface point pressed, relative to the patch centre [m].
    """

    scene: scenes.SceneSpec
    tissue: ModelParams | Network
    history: History
    clearance: float = 5e-4
    frames_every: int = 0
    at: tuple[float, float] = (0.0, 0.0)

    def __post_init__(self) -> None:
        if self.scene.grid is None:
            raise ProtocolError("a palpation needs a tissue grid (SceneSpec.grid)")
        if not 0 < self.clearance <= 0.05:
            raise ProtocolError(f"clearance must be in (0, 50 mm], got {self.clearance} m")
        if np.any(self.history.x < 0):
            raise ProtocolError("the protocol's depths must be >= 0 (into the tissue)")


def palpate(
    job: Palpation,
    progress: Callable[[float], None] | None = None,
    stream: Callable[[Recording], None] | None = None,
    stream_every: int = 100,
) -> Recording:
    """Run ``job`` at the world's time step (1 ms); see :meth:`Session.run`."""
    spec = scenes.SceneSpec(**{**vars(job.scene), "clearance": job.clearance})
    session = Session(spec, job.tissue)
    cx, cy = spec.patch_center
    path = ContactPath.press(
        job.history, (cx + job.at[0], cy + job.at[1]), job.clearance, session.timestep
    )
    driver = KinematicDriver(path) if session.scene.arm is None else PlannedArmDriver(path)
    return session.run(
        driver,
        frames_every=job.frames_every,
        stream=stream,
        stream_every=stream_every,
        progress=progress,
    )
