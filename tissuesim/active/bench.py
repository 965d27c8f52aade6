"""The benchmark: a strategy on a phantom with a seed, press by press, then scored.

One run: a :class:`~tissuesim.active.press.Presser` on the phantom's map (sensor noise
from the run's generator), the strategy asked for presses until it stops (or its
budget), the map estimated from all of them (:func:`tissuesim.active.estimate.estimate`,
the same estimator for every strategy, its outlines fitted through the press's
footprint on the phantom's healthy tissue) and scored (:mod:`tissuesim.active.score`).
Simulated time: every press's own duration plus the travel between presses (from the
patch centre, minimum-jerk at the kinematic indenter's speed).
"""

import math
import time

import numpy as np

from tissuesim.active.estimate import estimate
from tissuesim.active.footprint import Footprint
from tissuesim.active.phantoms import Phantom
from tissuesim.active.press import Presser, PressSetup, travel_time
from tissuesim.active.score import score
from tissuesim.active.strategies import make_strategy
from tissuesim.errors import TissueSimError
from tissuesim.stopping import check_stop


def run_one(
    strategy: str,
    phantom: Phantom,
    seed: int,
    setup: PressSetup | None = None,
    budget: int | None = None,
) -> dict:
    """One run's outputs (SI, JSON-ready; :mod:`tissuesim.active.score` for the scores)."""
    setup = setup or PressSetup()
    press_rng, strategy_rng, _ = run_generators(phantom, seed)
    presser = Presser(phantom.map, setup, press_rng)
    fp = Footprint.of(phantom.map.base, setup)  # the healthy tissue's law, known
    strat = make_strategy(strategy, setup.half_width, strategy_rng, budget, fp)
    presses, travel, sim_time, at = [], 0.0, 0.0, (0.0, 0.0)
    while (point := strat.next_press(presses)) is not None:
        check_stop()
        p = presser.press(*point)
        travel += math.dist(at, point)
        sim_time += travel_time(at, point, setup.travel_speed()) + p.duration
        at = point
        presses.append(p)
    out = {"presses": len(presses), "simulated_time_s": sim_time, "travel_m": travel}
    # the observations themselves: the map can be scored again without the physics
    out["press_log"] = [[p.x, p.y, p.stiffness, p.stiffness_se, p.duration] for p in presses]
    out.update(score_presses(presses, phantom, seed, setup))
    return out


def run_generators(phantom: Phantom, seed: int) -> list:
    """A run's three generators: the presses' sensor noise, the strategy's, the map's."""
    return np.random.default_rng([seed, phantom.seed]).spawn(3)


def score_presses(
    presses, phantom: Phantom, seed: int, setup: PressSetup | None = None, fit: bool = True
) -> dict:
    """The scores of the map of ``presses`` (of run ``seed`` on ``phantom``); the same as
    the run's own when ``presses`` are its ``press_log``: the map's generator is its own.
    ``fit`` False: the map's half-maximum outlines instead of the fitted ones."""
    setup = setup or PressSetup()
    if len(presses) < 2:
        return {}
    fp = Footprint.of(phantom.map.base, setup) if fit else None
    map_rng = run_generators(phantom, seed)[2]
    return score(estimate(presses, setup.half_width, map_rng, footprint=fp), phantom)


def run_bench(
    strategies: list[str],
    phantoms: list[Phantom],
    seeds: int,
    setup: PressSetup | None = None,
    budget: int | None = None,
    progress=None,
) -> list[dict]:
    """Every strategy on every phantom with seeds ``0..seeds-1``: rows in the sweep
    table's layout (``task_id, index, status, error, seed, in.*, out.*, wall_time_s,
    host``)."""
    import socket

    rows, index = [], 0
    for name in strategies:
        for ph in phantoms:
            for seed in range(seeds):
                t0 = time.perf_counter()
                status, error, out = "ok", None, {}
                try:
                    out = run_one(name, ph, seed, setup, budget)
                except TissueSimError as exc:  # a failed run is a row, as in a sweep
                    status, error = "failed", str(exc)
                rows.append(
                    {
                        "task_id": f"{name}/{ph.name}/{seed}",
                        "index": index,
                        "status": status,
                        "error": error,
                        "seed": seed,
                        "in.strategy": name,
                        "in.phantom": ph.name,
                        "in.set": ph.set,
                        **{f"out.{k}": v for k, v in out.items()},
                        "wall_time_s": time.perf_counter() - t0,
                        "host": socket.gethostname(),
                    }
                )
                index += 1
                if progress is not None:
                    progress(rows[-1])
    return rows
