"""The strategy contract: ``next_press(presses_so_far) -> (x, y) [m] or None to stop``."""

import math
from abc import ABC, abstractmethod
from collections.abc import Sequence
from typing import ClassVar

import numpy as np

from tissuesim.active.estimate import GPMap, eval_grid, fit_map
from tissuesim.active.press import Press
from tissuesim.errors import ProtocolError

Point = tuple[float, float]


class Strategy(ABC):
    """Chooses where to press next from the presses so far.

    Args:
        half_width: presses within +-half_width of the patch centre [m].
        rng: the strategy's own random generator (seeded by the caller).
        budget: most presses it asks for.
        footprint: the press's forward model
            (:class:`tissuesim.active.footprint.Footprint`), or None.
    """

    name: ClassVar[str]

    def __init__(
        self, half_width: float, rng: np.random.Generator, budget: int = 30, footprint=None
    ):
        if budget < 1:
            raise ProtocolError(f"a strategy needs a budget of at least 1 press, got {budget}")
        self.half_width, self.rng, self.budget = float(half_width), rng, int(budget)
        self.footprint = footprint  # the press's forward model, for strategies that use it

    @abstractmethod
    def next_press(self, presses: Sequence[Press]) -> Point | None:
        """Where to press next [m], or None to stop."""


SUPPORT = 2
"""Presses a found inclusion must rest on before a strategy stops on it."""


def supporting(presses, gp_map: GPMap) -> int:
    """Presses that read above the background plane of ``gp_map`` by the least contrast
    an inclusion is called (:data:`~tissuesim.active.estimate.MIN_CONTRAST`) plus
    :data:`~tissuesim.active.estimate.Z_FOUND` of their own noise (standard error and
    the grid's ripple)."""
    from tissuesim.active.estimate import MIN_CONTRAST, Z_FOUND, noise_variance

    xy = np.array([(p.x, p.y) for p in presses])
    excess = np.log([p.stiffness for p in presses]) - (gp_map.plane[0] + xy @ gp_map.plane[1:])
    bar = math.log1p(MIN_CONTRAST) + Z_FOUND * np.sqrt(noise_variance(presses))
    return int(np.sum(excess > bar))


def design(half_width: float, n: int = 3) -> list[Point]:
    """An ``n`` x ``n`` grid over the scan area, its outer points 2/3 of ``half_width``
    [m] out (each point the centre of its cell), serpentine."""
    v = (np.arange(n) - (n - 1) / 2) * (2 * half_width / n)
    pts = []
    for j, y in enumerate(v):
        row = [(float(x), float(y)) for x in v]
        pts += row if j % 2 == 0 else row[::-1]
    return pts


class GPStrategy(Strategy):
    """A Gaussian-process strategy: a 3 x 3 design first, then the candidate (0.5 mm
    grid) that maximises :meth:`acquisition`; optionally stops once the map's boundary
    uncertainty (:mod:`tissuesim.active.estimate`) is below ``stop_area`` [m^2]."""

    needs_level: ClassVar[bool] = False
    """Whether :meth:`acquisition` uses the boundary's level ``self.h``."""

    def __init__(
        self,
        half_width,
        rng,
        budget: int = 30,
        n_init: int = 3,
        stop_area: float | None = None,
        footprint=None,
    ):
        super().__init__(half_width, rng, budget, footprint)
        self.initial = design(half_width, n_init)[:budget]
        self.stop_area = stop_area
        self.candidates, _ = eval_grid(half_width)
        self.last_map: GPMap | None = None

    def next_press(self, presses):
        if len(presses) >= self.budget:
            return None
        if len(presses) < len(self.initial):
            return self.initial[len(presses)]
        self.last_map = fit_map(presses, self.rng, self.last_map)
        mu, sd = self.last_map.predict(self.candidates)
        if self.needs_level or self.stop_area is not None:
            self.h = self.level(presses, mu)
        if self.stop_area is not None and self.should_stop(mu, sd, presses):
            return None
        j = int(np.argmax(self.acquisition(mu, sd)))
        return float(self.candidates[j, 0]), float(self.candidates[j, 1])

    def level(self, presses, mu: np.ndarray) -> float:
        """The map's level ``h`` of the boundary (of the ``ln S`` excess ``mu`` on the
        candidates): the map's own (:func:`tissuesim.active.estimate.level`, half the
        peak), or with a footprint, once the map shows an inclusion, the level the
        outline fitted through it sits at (:func:`tissuesim.active.fit.boundary_level`)."""
        from tissuesim.active.estimate import estimate, level
        from tissuesim.active.fit import boundary_level

        if self.footprint is not None:
            # one start of the fit a press (the benchmark's map tries three)
            est = estimate(
                presses, self.half_width, self.rng, self.last_map, self.footprint, (1.0,)
            )
            if est.fitted is not None:
                h = boundary_level(est.fitted, self.footprint, self.last_map.plane)
                return max(h, level(np.zeros(1)))  # at least the least contrast
        return level(mu)

    def should_stop(self, mu: np.ndarray, sd: np.ndarray, presses) -> bool:
        """The boundary uncertainty (the ambiguous area) is below ``stop_area``, and an
        inclusion the map shows rests on at least :data:`SUPPORT` presses (a finding is
        replicated before the search ends on it: one noisy press of a 3 x 3 design made a
        uniform tissue's map show one, and the search stopped there)."""
        from tissuesim.active.estimate import BETA, EVAL_SPACING, detected

        ambiguous = np.abs(mu - self.h) < BETA * sd
        if float(ambiguous.sum() * EVAL_SPACING**2) >= self.stop_area:
            return False
        if not detected(mu, sd):
            return True  # nothing found: the uncertainty alone decides
        return supporting(presses, self.last_map) >= SUPPORT

    @abstractmethod
    def acquisition(self, mu: np.ndarray, sd: np.ndarray) -> np.ndarray:
        """Score of every candidate (the largest is pressed)."""
