"""Arms that hold an indenter: the PSM-like arm and example-robot-data arms.

:func:`load` gives an arm's Pinocchio kinematics (:class:`Arm`) and
:func:`mjcf_text` its MuJoCo model; both come from the same URDF.
"""

import importlib.metadata
from dataclasses import dataclass
from functools import cache
from pathlib import Path

import numpy as np

from tissuesim.arm import psm
from tissuesim.errors import SceneError
from tissuesim.paths import MODELS_PATH

PSM_URDF = MODELS_PATH / "psm" / "psm.urdf"
PSM_MJCF = MODELS_PATH / "psm" / "psm.xml"


@dataclass(frozen=True)
class ArmSpec:
    """How to load one arm.

    Attributes:
        urdf: path of the URDF.
        tip_frame: frame (and MJCF site) the indenter attaches to.
        home: home joint vector, tip pointing down (-z of the base).
        servo: joint -> (kp, kv, armature) of the MuJoCo position servos.
        locked: joints fixed at 0 and removed (e.g. the Panda's fingers).
        shaft_joints: for a remote-centre-of-motion arm (the PSM, whose base is
            the RCM), the joints that move the tool through it, insertion last;
            empty for other arms.
        source: where the numbers come from.
    """

    urdf: Path
    tip_frame: str
    home: tuple[float, ...]
    servo: dict[str, tuple[float, float, float]]
    locked: tuple[str, ...] = ()
    shaft_joints: tuple[str, ...] = ()
    source: str = ""


def _erd(relative: str) -> Path:
    """A file of example-robot-data (installed as data under the cmeel prefix)."""
    dist = importlib.metadata.distribution("example-robot-data")
    return Path(str(dist.locate_file(f"cmeel.prefix/share/example-robot-data/robots/{relative}")))


HALF_PI = np.pi / 2
ARMS: dict[str, ArmSpec] = {
    "psm": ArmSpec(
        PSM_URDF,
        "tool_tip",
        tuple(psm.HOME),
        {n: (s.kp, s.kv, s.armature) for n, s in psm.SERVO.items()},
        shaft_joints=psm.SHAFT_JOINTS,
        source="dVRK DH table and gains (docs/psm.md)",
    ),
    # Servo gains of the lab arms are not published for MuJoCo: estimates that
    # hold an indenter still to well below 0.1 mm against a few newtons.
    "ur5": ArmSpec(
        _erd("ur_description/urdf/ur5_robot.urdf"),
        "tool0",
        (0.0, -HALF_PI, HALF_PI, -HALF_PI, -HALF_PI, 0.0),
        {
            **{
                j: (10000.0, 300.0, 0.1)
                for j in ("shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint")
            },
            **{
                j: (2000.0, 40.0, 0.01) for j in ("wrist_1_joint", "wrist_2_joint", "wrist_3_joint")
            },
        },
        source="example-robot-data ur5_robot.urdf; servo gains: estimates",
    ),
    "panda": ArmSpec(
        _erd("panda_description/urdf/panda.urdf"),
        "panda_link8",
        (0.0, 0.0, 0.0, -HALF_PI, 0.0, HALF_PI, np.pi / 4),
        {
            **{f"panda_joint{i}": (10000.0, 300.0, 0.1) for i in range(1, 5)},
            **{f"panda_joint{i}": (2000.0, 40.0, 0.01) for i in range(5, 8)},
        },
        locked=("panda_finger_joint1", "panda_finger_joint2"),
        source="example-robot-data panda.urdf (fingers locked, hand mass kept); "
        "servo gains: estimates",
    ),
}


MOCAP = "mocap"
"""The kinematic indenter: no arm, the indenter follows its path exactly."""

CHOICES = (*ARMS, MOCAP)
"""What may drive the indenter (``SceneSpec.arm``, ``--arm``)."""

# Pinocchio is imported where it is used: the registry above is read by the command
# line's parser, which need not pay for it.


@cache
def pinocchio_model(name: str):
    """The arm's Pinocchio model (locked joints removed). A fresh copy per caller is needed
    when frames are added: use :func:`load`."""
    import pinocchio as pin

    spec = spec_of(name)
    model = pin.buildModelFromUrdf(str(spec.urdf))
    if spec.locked:
        ids = [model.getJointId(j) for j in spec.locked]
        model = pin.buildReducedModel(model, ids, pin.neutral(model))
    return model


def spec_of(name: str) -> ArmSpec:
    if name not in ARMS:
        raise SceneError(f"unknown arm {name!r} (known: {', '.join(ARMS)})")
    return ARMS[name]


def load(name: str, tcp_offset: float = 0.0):
    """Kinematics of arm ``name`` (an :class:`~tissuesim.arm.kinematics.Arm`) with its TCP
    ``tcp_offset`` [m] along the tip's +z."""
    import pinocchio as pin

    from tissuesim.arm.kinematics import Arm

    spec = spec_of(name)
    return Arm(
        name,
        pin.Model(pinocchio_model(name)),
        spec.tip_frame,
        tcp_offset,
        np.array(spec.home),
        shaft_joints=spec.shaft_joints,
    )


def mjcf_text(name: str) -> str:
    """The arm's MJCF text (robot only). The PSM's is the committed ``models/psm/psm.xml``."""
    if name == "psm":
        return PSM_MJCF.read_text()
    from tissuesim.arm.mjcf import arm_mjcf

    spec = spec_of(name)
    sites = {"tool_tip": spec.tip_frame, "attachment": spec.tip_frame}
    return arm_mjcf(pinocchio_model(name), name, spec.servo, sites, np.array(spec.home))


__all__ = ["ARMS", "CHOICES", "MOCAP", "ArmSpec", "load", "mjcf_text", "pinocchio_model", "spec_of"]
