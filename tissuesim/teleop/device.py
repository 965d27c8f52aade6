"""The master's haptic device: an MTM-like handle with a force limit and a force resolution.

The da Vinci Master Tool Manipulator (MTM) was the haptic device of the
thesis's palpation study (thesis section 6.3; docs/thesis.md section 9). The
device renders the force the teleoperation computes, saturated at its force
limit and quantised to its resolution, in one of two modes:

- ``shaft`` (1-DoF): only motion along the tool shaft; the other axes are
  locked, as in the study ("the orientation of the last four axes locked,
  allowing only z-axis motion", thesis section 6.4.1);
- ``cartesian`` (3-DoF): the handle moves in translation; the force is a
  3-vector, saturated by its norm.

Master frame: aligned with the world (x, y horizontal, z up); the pressing
direction is -z. Positions along the pressing axis are "travel" [m], positive
pressing; the force the device applies to the hand along the pressing axis is
"push-back" [N], positive when it resists pressing.

Where the numbers come from:

- force limit 50 N: the study's MTM forces "stayed below 50 N" (thesis
  section 6.4.1). The sentence names a limit beside it whose value is garbled
  in the project's copy, so 50 N is an upper bound seen in use, not an MTM
  datasheet value;
- force resolution 0.1 N: "the resolution of the PSM force feedback values
  was 0.1 N, which was taken into consideration in force scaling" (thesis
  section 6.3.1). tissuesim reads it as the resolution of the force commanded
  to the MTM: the upscaling (x10, x20) is what lifts tissue forces of tenths
  of a newton above it. That reading is an ambiguity (docs/teleop.md);
- handle mass, friction and travel: estimates (no published MTM values in the
  project's sources); the travel fits the study's 4 mm x 50 (200 mm).
"""

import math
from dataclasses import dataclass

from tissuesim.errors import ParameterError, require_finite

MODES = ("shaft", "cartesian")

MTM_FORCE_LIMIT = 50.0
"""[N] saturation of the rendered force (thesis section 6.4.1: the MTM forces stayed below 50 N;
an upper bound seen in the study, not a datasheet value)."""

MTM_FORCE_RESOLUTION = 0.1
"""[N] resolution of the rendered force (thesis section 6.3.1, the dVRK's force feedback
values; read as the resolution of the MTM's force command, see docs/teleop.md)."""

MTM_MASS = 0.2
"""[kg] apparent mass of the handle along the shaft axis: an estimate."""

MTM_DAMPING = 0.5
"""[N s/m] viscous friction of the handle: an estimate."""

MTM_TRAVEL = 0.25
"""[m] usable travel of the handle along each axis from its start: an estimate (the study's
depth upscaling, up to 4 mm x 50 = 200 mm, was "restricted by the workspace of the da
Vinci MTM", thesis section 6.4.1)."""


@dataclass(frozen=True)
class DeviceSpec:
    """An MTM-like haptic device, SI.

    Attributes:
        mode: ``shaft`` (1-DoF along the tool shaft) or ``cartesian`` (3-DoF).
        force_limit: largest force it renders [N] (norm in ``cartesian`` mode).
        force_resolution: quantum of the rendered force [N] (0: continuous).
        mass: apparent mass of the handle [kg].
        damping: viscous friction of the handle [N s/m].
        travel: usable travel from the start along each axis [m].
    """

    mode: str = "shaft"
    force_limit: float = MTM_FORCE_LIMIT
    force_resolution: float = MTM_FORCE_RESOLUTION
    mass: float = MTM_MASS
    damping: float = MTM_DAMPING
    travel: float = MTM_TRAVEL

    def __post_init__(self) -> None:
        if self.mode not in MODES:
            raise ParameterError(
                "mode", f"unknown device mode {self.mode!r} (known: shaft, cartesian)"
            )
        for name in ("force_limit", "mass", "travel"):
            require_finite(name, getattr(self, name))
        for name in ("force_resolution", "damping"):
            require_finite(name, getattr(self, name), strict=False)
        if self.force_resolution >= self.force_limit:
            raise ParameterError("force_resolution", "must be below the force limit")

    @property
    def lateral(self) -> bool:
        """Whether the handle moves sideways (``cartesian``)."""
        return self.mode == "cartesian"


class Device:
    """Renders forces on the hand as the device can: saturated, then quantised.

    :meth:`render` counts the ticks at which the request was saturated.
    """

    def __init__(self, spec: DeviceSpec):
        self.spec = spec
        self.saturated = 0

    def render(self, push: float, fx: float = 0.0, fy: float = 0.0) -> tuple[float, float, float]:
        """The force [N] the handle applies to the hand for the request ``push`` (along
        the pressing axis, positive resisting) and ``fx, fy`` (sideways, ``cartesian``
        mode only; ignored in ``shaft`` mode)."""
        s = self.spec
        if not s.lateral:
            fx = fy = 0.0
        norm = math.sqrt(push * push + fx * fx + fy * fy)
        if norm > s.force_limit:
            self.saturated += 1
            scale = s.force_limit / norm
            push, fx, fy = push * scale, fx * scale, fy * scale
        q = s.force_resolution
        if q > 0.0:
            push, fx, fy = q * round(push / q), q * round(fx / q), q * round(fy / q)
        return push, fx, fy
