"""One active palpation of a tissue map: a strategy's presses, the map they give, and the
depth of every inclusion it outlines.

The loop the benchmark scores and ``tissuesim scan --mode active`` runs: a
:class:`~tissuesim.active.press.Presser` on the map, the strategy asked for presses
until it stops (or its budget), the map estimated from them
(:func:`tissuesim.active.estimate.estimate`, the outlines fitted through the press's
footprint on the map's healthy tissue), then, for every fitted inclusion, presses at
its centre at :data:`tissuesim.active.depth.PRESS_DEPTHS` and its depth from their force
curves (:mod:`tissuesim.active.depth`). Simulated time: every press's own duration plus
the travel between presses, from the patch centre, minimum-jerk at the kinematic
indenter's speed.
"""

import math
from dataclasses import dataclass, field

import numpy as np

from tissuesim.active import depth as depth_model
from tissuesim.active.estimate import MapEstimate, estimate
from tissuesim.active.footprint import Footprint
from tissuesim.active.press import Press, Presser, PressSetup, travel_time
from tissuesim.active.strategies import make_strategy
from tissuesim.errors import ProtocolError
from tissuesim.stopping import check_stop
from tissuesim.tissue.maps import TissueMap


@dataclass(eq=False)
class ActivePalpation:
    """What one active palpation did and found.

    Attributes:
        presses: the strategy's presses (the map's), in order.
        estimate: the map and its fitted outlines, or None (fewer than 2 presses).
        depth_presses: per fitted inclusion, its presses at the depths of
            :data:`~tissuesim.active.depth.PRESS_DEPTHS` (empty lists without a fit).
        depths: per fitted inclusion, its :class:`~tissuesim.active.depth.DepthEstimate`
            (None where every depth press read below the sensor's step; an empty list
            without depth presses).
        travel_m: path length between presses, from the patch centre [m].
        simulated_time_s: presses' own time plus travel time [s].
    """

    presses: list
    estimate: MapEstimate | None
    depth_presses: list = field(default_factory=list)
    depths: list = field(default_factory=list)
    travel_m: float = 0.0
    simulated_time_s: float = 0.0

    def summary(self) -> dict:
        """JSON-ready (SI): press counts, time, travel, and per fitted inclusion its centre,
        semi-axes, angle, contrast and depth with its uncertainty."""
        fitted = self.estimate.fitted if self.estimate is not None else None
        shapes = fitted.shapes if fitted is not None else []
        inclusions = []
        depths = self.depths or [None] * len(shapes)
        for s, d in zip(shapes, depths, strict=True):
            inclusions.append(
                {
                    "centre_m": [float(v) for v in s.center],
                    "semi_axes_m": [float(v) for v in s.semi_axes],
                    "angle_rad": float(s.angle),
                    "stiffness_ratio_effective": float(s.stiffness_scale),
                    "depth_m": d.mean if d else None,
                    "depth_sd_m": d.sd if d else None,
                    "depth_interval_m": [d.low, d.high] if d else None,
                    "depth_ratio": d.ratio if d else None,
                }
            )
        return {
            "presses": len(self.presses),
            "depth_presses": sum(len(p) for p in self.depth_presses),
            "simulated_time_s": self.simulated_time_s,
            "travel_m": self.travel_m,
            "found": bool(self.estimate.found) if self.estimate is not None else False,
            "inclusions": inclusions,
        }


def generators(seed, salt: int = 0) -> list:
    """A palpation's three generators from ``seed`` (and ``salt``: a phantom's own seed):
    the presses' sensor noise, the strategy's, the map's."""
    return np.random.default_rng([seed, salt]).spawn(3)


def palpate(
    tissue: TissueMap,
    strategy: str,
    rngs: list,
    setup: PressSetup | None = None,
    budget: int | None = None,
    depth: bool = True,
) -> ActivePalpation:
    """``strategy`` on ``tissue`` (module doc) with the generators ``rngs``
    (:func:`generators`); ``depth`` False: no depth presses (none on the layer either:
    the depth model is the surface elements')."""
    setup = setup or PressSetup()
    press_rng, strategy_rng, map_rng = rngs
    presser = Presser(tissue, setup, press_rng)
    fp = Footprint.of(tissue.base, setup)  # the healthy tissue's law, known
    strat = make_strategy(strategy, setup.half_width, strategy_rng, budget, fp)
    run = ActivePalpation([], None)
    at = (0.0, 0.0)

    def press(point, d=None) -> Press:
        nonlocal at
        check_stop()
        p = presser.press(*point, depth=d)
        run.travel_m += math.dist(at, point)
        run.simulated_time_s += travel_time(at, point, setup.travel_speed()) + p.duration
        at = point
        return p

    while (point := strat.next_press(run.presses)) is not None:
        run.presses.append(press(point))
    if len(run.presses) >= 2:
        run.estimate = estimate(run.presses, setup.half_width, map_rng, footprint=fp)
    fitted = run.estimate.fitted if run.estimate is not None else None
    # the depth model is the surface elements' series mixing (tissuesim.active.depth)
    if depth and fitted is not None and setup.coupling == "columns":
        column = presser.scene.grid.thickness
        for shape in fitted.shapes:
            centre = tuple(
                float(np.clip(v, -setup.half_width, setup.half_width)) for v in shape.center
            )
            ps = [press(centre, d) for d in depth_model.PRESS_DEPTHS]
            curves = [(np.asarray(centre), *depth_model.curve_samples(p.curve)) for p in ps]
            background = math.exp(fitted.plane[0] + np.asarray(centre) @ fitted.plane[1:])
            sd = plane_sd(fitted, centre)
            run.depth_presses.append(ps)
            try:
                found = depth_model.estimate_depth(
                    curves, shape, tissue.base, setup, background, column, sd
                )
            except ProtocolError:  # every press read below the sensor's step: no depth
                found = None
            run.depths.append(found)
    return run


def plane_sd(fitted, at) -> float | None:
    """The standard deviation of the fitted background's ``ln S`` at ``at`` [m] (its
    parameters' covariance: ``ln S_bg`` and the slopes per mm), or None without one."""
    if getattr(fitted, "cov", None) is None:
        return None
    g = np.array([1.0, at[0] * 1e3, at[1] * 1e3])
    return float(math.sqrt(max(g @ fitted.cov[:3, :3] @ g, 0.0)))
