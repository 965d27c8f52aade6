"""Palpation strategies, one class per module, and their registry :data:`STRATEGIES`.

A strategy is made with the scan area's half width [m], its own random generator and a
press budget, and answers ``next_press(presses_so_far) -> (x, y) [m] or None`` (stop).
"""

from functools import partial

from tissuesim.active.strategies.base import GPStrategy, Strategy, design
from tissuesim.active.strategies.expected_improvement import GPExpectedImprovement
from tissuesim.active.strategies.level_set import GPLevelSet
from tissuesim.active.strategies.random_sampling import RandomSampling
from tissuesim.active.strategies.raster import Raster
from tissuesim.active.strategies.uncertainty import GPUncertainty
from tissuesim.errors import OptionError

STOP_AREA = 2e-6
"""[m^2] the stopping rule's bound on the boundary uncertainty (2 mm^2, 1.4 % of the
12 x 12 mm scan area)."""

STRATEGIES = {
    "raster": Raster,
    "random": RandomSampling,
    "gp-uncertainty": GPUncertainty,
    "gp-levelset": GPLevelSet,
    "gp-levelset-stop": partial(GPLevelSet, stop_area=STOP_AREA),
    "gp-ei": GPExpectedImprovement,
}
"""Name -> constructor ``(half_width, rng, budget=..., footprint=...)``."""


def make_strategy(
    name: str, half_width: float, rng, budget: int | None = None, footprint=None
) -> Strategy:
    """The strategy ``name`` (:data:`STRATEGIES`); ``budget`` None: its own default;
    ``footprint``: the press's forward model (:class:`tissuesim.active.footprint.Footprint`)."""
    if name not in STRATEGIES:
        raise OptionError(f"unknown strategy {name!r} (known: {', '.join(STRATEGIES)})")
    kw = {} if budget is None else {"budget": budget}
    return STRATEGIES[name](half_width, rng, footprint=footprint, **kw)


__all__ = [
    "STRATEGIES",
    "GPExpectedImprovement",
    "GPLevelSet",
    "GPStrategy",
    "GPUncertainty",
    "RandomSampling",
    "Raster",
    "Strategy",
    "design",
    "make_strategy",
]
