"""Measured curves prepared for fitting: the simulation grid and the fitted samples.

Every curve is simulated under its own measured depth history (the thesis's
"non-ideal step" correction, section 4.1.2, taken to its end), optionally with
a fast loading replaced by an ideal step to reproduce the thesis's bias.
"""

from dataclasses import dataclass

import numpy as np

from tissuesim.curves import Curve
from tissuesim.errors import ParameterError, ProtocolError

MAX_SIM_DT = 0.02
"""Largest simulation step [s]: coarser data are sub-stepped (depth linear in between)."""

SMALL_STRAIN = (0.005, 0.05)
"""Engineering-strain window of the small-strain modulus (0.5-5 %), on the loading."""


@dataclass(frozen=True, eq=False)
class FitCurve:
    """One measured curve prepared for fitting.

    Attributes:
        name: file name (for reports).
        t_sim, x_sim: the simulated history [s], [m] (data samples plus sub-steps).
        at: indices into ``t_sim`` of the fitted samples.
        f: measured forces [N] at the fitted samples.
        peak: largest absolute measured force [N] of the fitted samples.
        ideal_step: True when the loading was replaced by an ideal step.
        height: specimen height [m] (None: unknown; the small-strain modulus needs it).
    """

    name: str
    t_sim: np.ndarray
    x_sim: np.ndarray
    at: np.ndarray
    f: np.ndarray
    peak: float
    ideal_step: bool = False
    height: float | None = None

    @property
    def t(self) -> np.ndarray:
        """Times [s] of the fitted samples."""
        return self.t_sim[self.at]

    @property
    def x(self) -> np.ndarray:
        """Depths [m] of the fitted samples."""
        return self.x_sim[self.at]

    @property
    def samples(self) -> int:
        return int(self.at.size)

    def small_strain(self) -> np.ndarray | None:
        """Indices of the fitted samples on the loading with engineering strain in
        :data:`SMALL_STRAIN` (None without a height, or with fewer than 3 samples there)."""
        if self.height is None or self.ideal_step:
            return None
        x = self.x
        end, _ = loading_end(x, self.t)
        strain = x[: end + 1] / self.height
        idx = np.flatnonzero((strain >= SMALL_STRAIN[0]) & (strain <= SMALL_STRAIN[1]))
        return idx if idx.size >= 3 else None


def small_strain_modulus(x: np.ndarray, f: np.ndarray) -> float:
    """Least-squares slope dF/dx [N/m] of forces ``f`` [N] against depths ``x`` [m]
    (the tangent modulus of the window, as a force per depth: times height / area it is
    the Young's modulus [Pa])."""
    a = np.column_stack([x, np.ones_like(x)])
    return float(np.linalg.lstsq(a, f, rcond=None)[0][0])


def loading_end(x: np.ndarray, t: np.ndarray) -> tuple[int, bool]:
    """Index where the depth first reaches 99 % of its maximum, and whether a hold follows.

    A hold is a following stretch at least as long as the loading during
    which the depth stays within 2 % of its maximum.
    """
    xmax = float(np.max(x))
    i = int(np.argmax(x >= 0.99 * xmax))
    after = x[i:] >= 0.98 * xmax
    held = bool(np.all(after)) and (t[-1] - t[i]) >= (t[i] - t[0])
    return i, held


def prepare(
    curve: Curve,
    ideal_step: bool = False,
    max_dt: float = MAX_SIM_DT,
    name: str = "",
    height: float | None = None,
) -> FitCurve:
    """Simulation grid and fitted samples of a measured curve.

    With ``ideal_step`` a curve that loads and then holds is fitted as the
    thesis did: the depth jumps to the hold depth when the loading ends, and
    only the hold is fitted. Curves without a hold are left as they are.
    ``height`` [m] is the specimen's height (for the small-strain modulus).
    """
    if curve.f is None:
        raise ProtocolError(f"{curve.source}: a curve to fit needs a force column")
    if height is not None and not height > 0:
        raise ParameterError("height", f"must be > 0 [m], got {height}")
    t, x, f = curve.t - curve.t[0], curve.x, curve.f
    if not np.max(np.abs(f)) > 0:
        raise ProtocolError(f"{curve.source}: the force is zero everywhere: nothing to fit")
    if not np.max(x) > 0:
        raise ProtocolError(f"{curve.source}: the depth never becomes positive (compression)")
    step = False
    if ideal_step:
        i, held = loading_end(x, t)
        if held:
            t, x, f = t[i:] - t[i], np.full(t.size - i, x[i:].mean()), f[i:]
            step = True
    # sub-steps: each data interval split into equal parts of at most max_dt
    parts = np.maximum(1, np.ceil(np.diff(t) / max_dt).astype(int))
    at = np.concatenate([[0], np.cumsum(parts)])
    t_sim = np.interp(np.arange(at[-1] + 1), at, t)
    x_sim = np.interp(np.arange(at[-1] + 1), at, x)
    return FitCurve(
        name=name or curve.source,
        t_sim=t_sim,
        x_sim=x_sim,
        at=at,
        f=np.asarray(f, dtype=float),
        peak=float(np.max(np.abs(f))),
        ideal_step=step,
        height=height,
    )
