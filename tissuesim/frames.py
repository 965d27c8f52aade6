"""Frames, rotations and quaternion conventions: stated once, converted only here.

Frames
    ``world``: z up; the tissue surface is the plane z = 0 over the patch and
    indentation depth is positive downwards (into the tissue, -z).
    ``base``: an arm's own base frame, the frame of its URDF root. For the
    PSM it is the remote centre of motion (RCM), the frame of the dVRK's DH
    table (docs/psm.md); at q = 0 its shaft points along -z.
    ``tip``: the tool-tip frame (PSM: the dVRK's tool-tip frame; UR5/Panda:
    the flange). Indenters hang off the tip along its +z axis.

Names carry frames: ``p_tip_base`` is the tip's position in the base frame,
``T_world_base`` maps base coordinates to world coordinates (4x4, SI).

Quaternions
    MuJoCo (MJCF ``quat``, ``mjData.xquat``): scalar first, ``w x y z``.
    Pinocchio / Eigen (``pin.Quaternion.coeffs()``) and scipy's
    ``Rotation.as_quat()``: scalar last, ``x y z w``.
    URDF orientations are ``rpy``: fixed-axis roll about x, then pitch about y,
    then yaw about z, ``R = Rz(yaw) Ry(pitch) Rx(roll)``.
"""

import math

import numpy as np


def quat_wxyz(R: np.ndarray) -> np.ndarray:
    """MuJoCo quaternion (w, x, y, z) of a rotation matrix, with w >= 0.

    Shepperd's method: the largest of the four squared components is taken from the
    diagonal and the others from the off-diagonal sums, so no division is by a small
    number (no scipy here: this module is on the command line's start-up path).
    """
    R = np.asarray(R, dtype=float)
    trace = R[0, 0] + R[1, 1] + R[2, 2]
    squares = np.array(
        [1 + trace, 1 + 2 * R[0, 0] - trace, 1 + 2 * R[1, 1] - trace, 1 + 2 * R[2, 2] - trace]
    )  # 4 q_i^2
    i = int(np.argmax(squares))
    s = 2.0 * math.sqrt(squares[i])  # 4 |q_i|
    sums = {
        0: (R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]),
        1: (R[2, 1] - R[1, 2], R[0, 1] + R[1, 0], R[0, 2] + R[2, 0]),
        2: (R[0, 2] - R[2, 0], R[0, 1] + R[1, 0], R[1, 2] + R[2, 1]),
        3: (R[1, 0] - R[0, 1], R[0, 2] + R[2, 0], R[1, 2] + R[2, 1]),
    }[i]
    others = [j for j in range(4) if j != i]
    q = np.empty(4)
    q[i] = s / 4
    q[others] = np.array(sums) / s
    q /= np.linalg.norm(q)
    return q if q[0] >= 0 else -q


def matrix_from_wxyz(q: np.ndarray) -> np.ndarray:
    """Rotation matrix of a MuJoCo quaternion (w, x, y, z) (normalised first)."""
    w, x, y, z = np.asarray(q, dtype=float) / np.linalg.norm(q)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def urdf_rpy(R: np.ndarray) -> np.ndarray:
    """URDF ``rpy`` [rad] of a rotation matrix (``R = Rz(y) Ry(p) Rx(r)``).

    At gimbal lock (pitch = +-pi/2, which the PSM's DH frames hit) yaw is set
    to 0 and roll carries the remaining rotation; the matrix is exact either way.
    """
    R = np.asarray(R, dtype=float)
    cp = math.hypot(R[0, 0], R[1, 0])
    pitch = math.atan2(-R[2, 0], cp)
    if cp > 1e-9:
        return np.array([math.atan2(R[2, 1], R[2, 2]), pitch, math.atan2(R[1, 0], R[0, 0])])
    return np.array([math.atan2(-R[1, 2], R[1, 1]), pitch, 0.0])


def transform(R: np.ndarray | None = None, p: np.ndarray | None = None) -> np.ndarray:
    """4x4 homogeneous transform from a rotation and a translation [m]."""
    T = np.eye(4)
    if R is not None:
        T[:3, :3] = R
    if p is not None:
        T[:3, 3] = p
    return T


def rot_x(angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def rot_z(angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
