"""The PSM-like arm's single source of truth: the dVRK's modified-DH table.

Every number of the kinematics is from the da Vinci Research Kit controller
(``jhu-dvrk/sawIntuitiveResearchKit``: ``share/kinematic/PSM.json`` for joints
1-3, ``share/tool/LARGE_NEEDLE_DRIVER_400006.json`` for the tool); docs/psm.md
names the versions read and the rounding. ``models/psm/psm.urdf`` and
``models/psm/psm.xml`` are generated from this module by
``scripts/generate_psm.py``; a test keeps the committed files equal to what
the generator writes.

Modified (Craig) DH: the transform from frame i-1 to frame i is

.. math::

    T_{i-1,i} = R_x(\\alpha_i)\\, T_x(a_i)\\, R_z(\\theta_i)\\, T_z(d_i),

with ``theta_i = q_i + offset`` (revolute) or ``d_i = q_i + offset``
(prismatic). The parallelogram that keeps the shaft through the remote centre
of motion (RCM) is replaced by this equivalent serial chain, whose base frame
is the RCM.
"""

import math
from dataclasses import dataclass

import numpy as np

from tissuesim.frames import rot_x, rot_z, transform, urdf_rpy


@dataclass(frozen=True)
class DHRow:
    """One joint of the modified-DH table, SI ([rad], [m], [N m] or [N])."""

    joint: str
    link: str
    kind: str  # "revolute" or "prismatic"
    alpha: float
    a: float
    theta: float
    d: float
    offset: float
    lower: float
    upper: float
    effort: float

    def fixed_transform(self) -> np.ndarray:
        """The constant part of T_{i-1,i}, before the joint's own motion about/along z."""
        theta = self.theta + (self.offset if self.kind == "revolute" else 0.0)
        d = self.d + (self.offset if self.kind == "prismatic" else 0.0)
        return (
            transform(rot_x(self.alpha))
            @ transform(p=[self.a, 0.0, 0.0])
            @ transform(rot_z(theta))
            @ transform(p=[0.0, 0.0, d])
        )


PI = math.pi
# dVRK PSM.json (joints 1-3), LARGE_NEEDLE_DRIVER_400006.json (joints 4-6); docs/psm.md
DH_TABLE: tuple[DHRow, ...] = (
    DHRow("outer_yaw", "yaw_link", "revolute", PI / 2, 0.0, 0.0, 0.0, PI / 2, -1.588, 1.588, 3.316),
    DHRow(
        "outer_pitch",
        "pitch_link",
        "revolute",
        -PI / 2,
        0.0,
        0.0,
        0.0,
        -PI / 2,
        -0.925,
        0.925,
        3.316,
    ),
    DHRow(
        "insertion", "insertion_link", "prismatic", PI / 2, 0.0, 0.0, 0.0, -0.4318, 0.0, 0.24, 9.878
    ),
    DHRow("tool_roll", "tool_link", "revolute", 0.0, 0.0, 0.0, 0.4162, 0.0, -4.538, 4.538, 0.33),
    DHRow(
        "wrist_pitch",
        "wrist_pitch_link",
        "revolute",
        -PI / 2,
        0.0,
        0.0,
        0.0,
        -PI / 2,
        -1.396,
        1.396,
        0.25,
    ),
    DHRow(
        "wrist_yaw",
        "wrist_yaw_link",
        "revolute",
        -PI / 2,
        0.0091,
        0.0,
        0.0,
        -PI / 2,
        -1.396,
        1.396,
        0.20,
    ),
)

R_WRIST_TIP = np.array([[0.0, -1.0, 0.0], [0.0, 0.0, 1.0], [-1.0, 0.0, 0.0]])
"""Tool-tip rotation relative to the wrist-yaw frame, no translation (dVRK tooltip-offset)."""

JOINT_NAMES = tuple(row.joint for row in DH_TABLE)
SHAFT_JOINTS = ("outer_yaw", "outer_pitch", "insertion")
"""The joints that move the tool through the RCM (the wrist stays straight); the last
one slides the tool along its shaft."""
HOME = np.array([0.0, 0.0, 0.08, 0.0, 0.0, 0.0])
"""Home posture [rad, rad, m, rad, rad, rad]: shaft straight down, tip 73.5 mm past the RCM.

The dVRK is said to keep the tip at least 45 mm beyond the RCM in normal use
(docs/psm.md: not traced to a dVRK file).
"""


@dataclass(frozen=True)
class LinkInertia:
    """Mass [kg], centre of mass [m] and principal moments [kg m^2] in the link frame."""

    mass: float
    com: tuple[float, float, float]
    inertia: tuple[float, float, float]
    source: str


# Masses of joints 1-3 from the dVRK's share/kinematic/PSM_Si_physical.json
# (docs/psm.md); the three pitch (parallelogram) links are lumped into one body
# at the RCM. That file's centres of mass are in its own parallelogram frames and
# it gives no moments or tool masses: rough estimates that give plausible
# dynamics (the real arm, like this model, compensates gravity).
INERTIA: dict[str, LinkInertia] = {
    "yaw_link": LinkInertia(
        0.994, (0.0, 0.0, 0.0), (0.01, 0.01, 0.01), "mass: PSM_Si_physical.json; moments: estimate"
    ),
    "pitch_link": LinkInertia(
        1.005 + 2.060 + 2.041,
        (0.0, 0.0, 0.0),
        (0.05, 0.05, 0.05),
        "mass: sum of the three pitch links, PSM_Si_physical.json; moments: estimate",
    ),
    "insertion_link": LinkInertia(
        0.637,
        (0.0, 0.0, 0.0),
        (0.002, 0.002, 0.002),
        "mass: PSM_Si_physical.json; moments: estimate",
    ),
    # instrument: a 0.4162 m shaft of about 0.1 kg (estimate), centre at mid-shaft
    "tool_link": LinkInertia(
        0.1,
        (0.0, 0.0, -0.2081),
        (1.44e-3, 1.44e-3, 1e-6),
        "estimate: 0.1 kg rod of the shaft length",
    ),
    "wrist_pitch_link": LinkInertia(0.005, (0.0, 0.0, 0.0), (1e-7, 1e-7, 1e-7), "estimate"),
    "wrist_yaw_link": LinkInertia(0.005, (0.0, 0.0, 0.0), (1e-7, 1e-7, 1e-7), "estimate"),
}


@dataclass(frozen=True)
class Servo:
    """Position-servo gains: kp [N m/rad or N/m], kv [N m s/rad or N s/m], armature."""

    kp: float
    kv: float
    armature: float
    source: str


# Joint PID gains of the real arm (dVRK share/pid/sawControllersPID-PSM.json,
# docs/psm.md): yaw P 120 / D 6, pitch P 120 / D 5, insertion P 6000 / D 200.
# The tool's published gains act on its actuator discs, not its joints (estimates).
# Armatures are estimates that keep the light wrist well conditioned at 1 ms.
SERVO: dict[str, Servo] = {
    "outer_yaw": Servo(120.0, 6.0, 0.01, "dVRK PID gains (docs/psm.md)"),
    "outer_pitch": Servo(120.0, 5.0, 0.01, "dVRK PID gains (docs/psm.md)"),
    "insertion": Servo(6000.0, 200.0, 0.1, "dVRK PID gains (docs/psm.md)"),
    "tool_roll": Servo(2.0, 0.05, 1e-4, "estimate"),
    "wrist_pitch": Servo(2.0, 0.05, 1e-4, "estimate"),
    "wrist_yaw": Servo(2.0, 0.05, 1e-4, "estimate"),
}


def urdf() -> str:
    """The PSM-like arm as URDF text (deterministic: the committed file is this)."""
    lines = [
        '<?xml version="1.0"?>',
        "<!-- Generated by scripts/generate_psm.py from tissuesim/arm/psm.py; do not edit.",
        "     Kinematics: dVRK modified-DH table (sources: docs/psm.md). -->",
        '<robot name="psm">',
        '  <link name="base"/>',
    ]
    parent = "base"
    for row in DH_TABLE:
        T = row.fixed_transform()
        inertia = INERTIA[row.link]
        kind = "revolute" if row.kind == "revolute" else "prismatic"
        lines += [
            f'  <joint name="{row.joint}" type="{kind}">',
            f'    <parent link="{parent}"/>',
            f'    <child link="{row.link}"/>',
            f'    <origin xyz="{_vec(T[:3, 3])}" rpy="{_vec(urdf_rpy(T[:3, :3]))}"/>',
            '    <axis xyz="0 0 1"/>',
            f'    <limit lower="{row.lower!r}" upper="{row.upper!r}" effort="{row.effort!r}" '
            'velocity="10.0"/>',
            "  </joint>",
            f'  <link name="{row.link}">',
            "    <inertial>",
            f'      <origin xyz="{_vec(inertia.com)}" rpy="0 0 0"/>',
            f'      <mass value="{inertia.mass!r}"/>',
            f'      <inertia ixx="{inertia.inertia[0]!r}" ixy="0" ixz="0" '
            f'iyy="{inertia.inertia[1]!r}" iyz="0" izz="{inertia.inertia[2]!r}"/>',
            "    </inertial>",
            "  </link>",
        ]
        parent = row.link
    lines += [
        '  <joint name="tool_tip_joint" type="fixed">',
        f'    <parent link="{parent}"/>',
        '    <child link="tool_tip"/>',
        f'    <origin xyz="0 0 0" rpy="{_vec(urdf_rpy(R_WRIST_TIP))}"/>',
        "  </joint>",
        '  <link name="tool_tip"/>',
        "</robot>",
        "",
    ]
    return "\n".join(lines)


def _vec(v) -> str:
    """Shortest exact text of each float (repr round-trips), tiny noise zeroed."""
    return " ".join(repr(float(x)) if abs(x) > 1e-15 else "0" for x in v)


SITES = {"rcm": "base", "tool_tip": "tool_tip", "attachment": "tool_tip"}
"""MJCF sites: the RCM (base origin), the dVRK tool tip, and where indenters attach."""


def mjcf_text() -> str:
    """The PSM-like arm as MJCF (robot only), built from :func:`urdf` through Pinocchio."""
    import pinocchio as pin

    from tissuesim.arm.mjcf import arm_mjcf

    servo = {name: (s.kp, s.kv, s.armature) for name, s in SERVO.items()}
    return arm_mjcf(
        pin.buildModelFromXML(urdf()),
        "psm",
        servo,
        SITES,
        HOME,
        radius=0.0042,
        comments=(
            "Generated by scripts/generate_psm.py from tissuesim/arm/psm.py; do not edit.",
            "Kinematics: dVRK modified-DH table (sources: docs/psm.md); masses, gains:",
            "models/psm/README.md. Shaft radius 4.2 mm: an 8.4 mm instrument (estimate).",
        ),
    )
