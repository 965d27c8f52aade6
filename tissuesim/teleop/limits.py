"""Where a teleoperated slave may be sent: the workspace box, the tissue's measured depth and
the force the operator can still feel, enforced at the slave whatever the master asks.

The master (the operator model, or an external one whose packets may say anything)
only proposes a target. Before the slave's architecture sees it, :class:`Guard` cuts it:

- ``depth``: never deeper than :attr:`SlaveLimits.depth` below the undeformed surface
  (by default the workspace box's 8 mm; ``tissuesim teleop`` lowers it to the tissue's
  measured depth unless ``--force``);
- ``above`` and ``lateral``: never outside the workspace box above the surface and
  beside the patch centre;
- ``force``: while the slave measures at least :attr:`SlaveLimits.force`, the target goes
  no deeper than the slave's current command (``tissuesim teleop`` sets it to the force
  the device saturates at, ``force_limit / force_scale``: pressing harder the operator
  would feel nothing more);
- ``speed``: the target goes deeper than the slave's command by at most ``speed x dt``
  per tick, and slows down over the last :data:`APPROACH` before the depth limit
  (linearly, to a creep), so that the arm stops near the limit instead of running past
  it (the servo lags its command by 0.16 mm at 50 mm/s and, stopped suddenly, runs on by
  0.23 mm). Default 50 mm/s, the study's step-like loading
  (thesis section 6.3.2), also the fastest rate the study's samples were measured at.

Each tick at which a cut changed the target is counted by its reason
(:attr:`Guard.counts`), and the deepest target asked for is kept, so that a summary can
say what happened. :func:`step_towards` is the bridge's rate limit: a set-point moves
towards its newest command by at most what the arm can follow each tick.
"""

import math
from collections import Counter
from dataclasses import dataclass

import numpy as np

from tissuesim.errors import ParameterError

WORKSPACE_BOX = (0.015, 0.015, 0.008, 0.03)
"""[m] half-sides x, y of the workspace box around the patch centre, and how far below and
above the undeformed surface it reaches (our choice: the 20 x 20 mm patch plus a margin, twice
the study's 4 mm in depth, room to approach above)."""

APPROACH = 1e-3
"""[m] the slave slows down over this much before its depth limit (at 50 mm/s a 20 ms time
constant). Measured on the lumped slave jumping from rest towards 1 m deep: it runs past the
4 mm by 148 um with 0.5 mm of approach, 15 um with 1 mm, 10 um with 2 mm
(tests/test_teleop_limits.py)."""

CREEP = 1e-3
"""[m/s] the slowest approach to the depth limit (so that it is reached: the servo's lag at
this speed is about a micrometre)."""

LIMITS = ("depth_limited", "force_limited", "speed_limited", "workspace_limited")
"""Why a slave target is cut (each tick counted)."""


@dataclass(frozen=True)
class SlaveLimits:
    """Where the slave's target may go, SI, at the slave's scale.

    Attributes:
        depth: deepest target below the undeformed surface [m].
        above: highest target above it [m].
        lateral: largest sideways offset from the patch centre, each axis [m].
        force: measured normal force [N] from which the target may go no deeper
            (``inf``: no such limit).
        speed: fastest the target may go deeper than the slave's command [m/s].
    """

    depth: float = WORKSPACE_BOX[2]
    above: float = WORKSPACE_BOX[3]
    lateral: float = WORKSPACE_BOX[0]
    force: float = math.inf
    speed: float = 0.05

    def __post_init__(self) -> None:
        for name in ("depth", "above", "lateral", "speed"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ParameterError(name, f"must be finite and > 0, got {value}")
        if not (self.force > 0 and not math.isnan(self.force)):
            raise ParameterError("force", f"must be > 0 (inf: none), got {self.force} N")

    def as_dict(self) -> dict:
        force = self.force if math.isfinite(self.force) else None
        return {
            "depth_m": self.depth,
            "above_m": self.above,
            "lateral_m": self.lateral,
            "force_N": force,
            "speed_m_s": self.speed,
        }


def depth_limit(validity, force: bool = False) -> float:
    """[m] the deepest a slave may go in a tissue of library ``validity`` (a
    :class:`~tissuesim.library.Validity` or None): the workspace box, never the tissue's
    thickness, and not beyond its measured depth unless ``force``."""
    depth = WORKSPACE_BOX[2]
    if validity is not None and validity.thickness_m is not None:
        depth = min(depth, validity.thickness_m)
    if validity is not None and not force:
        depth = min(depth, validity.depth_m)
    return depth


class Guard:
    """Cuts slave targets to ``limits`` and counts every cut."""

    def __init__(self, limits: SlaveLimits):
        self.limits = limits
        self.counts: Counter = Counter()
        self.deepest_asked = -math.inf  # [m] the deepest target a master asked for

    def cap(self, command: float, force: float, dt: float) -> tuple[float, bool]:
        """The deepest target [m] allowed this tick, and whether the felt force sets it;
        the slave at ``command`` [m] measuring ``force`` [N], ``dt`` [s] the tick."""
        lim = self.limits
        if force >= lim.force:
            return min(lim.depth, command), True
        slow = min(1.0, max(lim.depth - command, 0.0) / APPROACH)
        step = max(lim.speed * dt * slow, CREEP * dt)  # reaches the limit, slowly
        return min(lim.depth, command + step), False

    def target(self, depth: float, x: float, y: float, cap) -> tuple[float, float, float]:
        """A master's target ``depth, x, y`` [m] cut to the box and to ``cap`` (from
        :meth:`cap`); each cut counted."""
        lim = self.limits
        self.deepest_asked = max(self.deepest_asked, depth)
        depth = self.held(depth, cap)
        inside = -lim.above <= depth and abs(x) <= lim.lateral and abs(y) <= lim.lateral
        if not inside:
            self.counts["workspace_limited"] += 1
            depth = max(depth, -lim.above)
            x = min(max(x, -lim.lateral), lim.lateral)
            y = min(max(y, -lim.lateral), lim.lateral)
        return depth, x, y

    def held(self, target: float, cap) -> float:
        """A target [m] cut to ``cap`` (from :meth:`cap`; counted by its reason)."""
        deepest, by_force = cap
        if target <= deepest:
            return target
        if by_force:
            self.counts["force_limited"] += 1
        elif target > self.limits.depth:
            self.counts["depth_limited"] += 1
        else:
            self.counts["speed_limited"] += 1
        return deepest


def step_towards(current: np.ndarray, target: np.ndarray, limit: np.ndarray) -> np.ndarray:
    """``current`` moved towards ``target`` by at most ``limit`` per component: a set-point
    follows its newest command at what the arm (or a master's handle) can follow."""
    return current + np.clip(target - current, -limit, limit)
