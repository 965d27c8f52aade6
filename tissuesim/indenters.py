"""Indenters: flat punch, wedge ("line") and sphere, sized from their model files.

``models/indenters/<kind>.xml`` holds each indenter's structure, material and
contact parameters; :func:`indenter_mjcf` sets its dimensions. In the
indenter frame the origin is the arm's attachment site and +z the pressing
direction; the contact point (site ``tcp``) is at ``z = length``.
"""

import math
import os
from dataclasses import dataclass

from tissuesim.errors import SceneError
from tissuesim.paths import MODELS_PATH

KINDS = ("flat", "wedge", "sphere")
STEM = 0.005  # [m] stem between the attachment and the working part
BODY = 0.005  # [m] thickness of the flat face plate; the wedge prism is 2 x this high
WEDGE_ANGLE = math.radians(30.0)  # included tip angle, thesis section 4.3.3


@dataclass(frozen=True)
class Indenter:
    """An indenter's shape, SI.

    Attributes:
        kind: ``flat``, ``wedge`` or ``sphere``.
        size: flat: side of the square face [m]; wedge: edge length [m]
            (thesis: 30 mm); sphere: radius [m].
        angle: wedge included tip angle [rad] (thesis: 30 deg).
    """

    kind: str = "flat"
    size: float = 0.03
    angle: float = WEDGE_ANGLE

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise SceneError(f"unknown indenter {self.kind!r} (known: {', '.join(KINDS)})")
        if not (math.isfinite(self.size) and 1e-4 <= self.size <= 0.5):
            raise SceneError(f"indenter size must be between 0.1 mm and 500 mm, got {self.size} m")
        if not 0 < self.angle < math.pi:
            raise SceneError(f"wedge angle must be between 0 and 180 deg, got {self.angle} rad")

    @property
    def length(self) -> float:
        """Attachment site to contact point [m]."""
        if self.kind == "flat":
            return STEM + BODY
        if self.kind == "wedge":
            return STEM + 2 * BODY
        return STEM + 2 * self.size

    @staticmethod
    def default(kind: str) -> "Indenter":
        """Flat 30 mm (larger than the 20 mm patch), wedge 30 mm at 30 deg, sphere r 5 mm."""
        return Indenter(kind, {"flat": 0.03, "wedge": 0.03, "sphere": 0.005}.get(kind, 0.03))


def indenter_mjcf(ind: Indenter):
    """The indenter's MJCF model (a dm_control ``mjcf.RootElement``), sized as ``ind`` says."""
    os.environ.setdefault("MUJOCO_GL", "disable")  # never rendered through dm_control
    from dm_control import mjcf  # here: 0.5 s of import the command line need not pay

    root = mjcf.from_path(str(MODELS_PATH / "indenters" / f"{ind.kind}.xml"))
    face = root.find("geom", "face")
    L = ind.length
    if ind.kind == "flat":
        face.size = [ind.size / 2, ind.size / 2, BODY / 2]
        face.pos = [0.0, 0.0, L - BODY / 2]
    elif ind.kind == "wedge":
        h = 2 * BODY
        w, x = h * math.tan(ind.angle / 2), ind.size / 2
        top = L - h
        root.find("mesh", "wedge").vertex = [
            -x,
            -w,
            top,
            x,
            -w,
            top,
            -x,
            w,
            top,
            x,
            w,
            top,
            -x,
            0.0,
            L,
            x,
            0.0,
            L,
        ]
    else:
        face.size = [ind.size]
        face.pos = [0.0, 0.0, L - ind.size]
        # the stem reaches the ball's centre, whatever its size (it poked past small balls)
        stem = root.find("geom", "stem")
        stem.size = [stem.size[0], (L - ind.size) / 2]
        stem.pos = [0.0, 0.0, (L - ind.size) / 2]
    root.find("site", "tcp").pos = [0.0, 0.0, L]
    return root
