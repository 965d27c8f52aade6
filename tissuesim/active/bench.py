"""The benchmark: a strategy on a phantom with a seed, then scored.

One run: an active palpation of the phantom's map (:func:`tissuesim.active.palpate.palpate`:
the strategy's presses, the map with its fitted outlines, the same estimator for every
strategy, and each outlined inclusion's depth), scored against the phantom's truth
(:mod:`tissuesim.active.score`, and :func:`depth_scores`).
"""

import math
import time

import numpy as np

from tissuesim.active.estimate import estimate
from tissuesim.active.footprint import Footprint
from tissuesim.active.palpate import ActivePalpation, generators, palpate
from tissuesim.active.phantoms import Phantom
from tissuesim.active.press import PressSetup
from tissuesim.active.score import PATCH, score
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
    run = palpate(phantom.map, strategy, run_generators(phantom, seed), setup, budget)
    summary = run.summary()
    out = {k: summary[k] for k in ("presses", "depth_presses", "simulated_time_s", "travel_m")}
    # the observations themselves: the map can be scored again without the physics
    out["press_log"] = [[p.x, p.y, p.stiffness, p.stiffness_se, p.duration] for p in run.presses]
    if run.estimate is not None:
        out.update(score(run.estimate, phantom))
    out.update(depth_scores(run, phantom))
    return out


def run_generators(phantom: Phantom, seed: int) -> list:
    """A run's three generators: the presses' sensor noise, the strategy's, the map's."""
    return generators(seed, phantom.seed)


def depth_scores(run: ActivePalpation, phantom: Phantom) -> dict:
    """Per true inclusion outlined by a fitted one (the fitted centre within the true
    one's equivalent radius plus 2 mm of its centre, the nearest): the estimated depth's
    error [m] and the error over its standard deviation; the means over those inclusions,
    and the estimated depth and its sd of the first (None where nothing is matched)."""
    fitted = run.estimate.fitted if run.estimate is not None else None
    shapes = fitted.shapes if fitted is not None and run.depths else []
    errors, z = [], []
    for truth in phantom.truth(PATCH):
        if not shapes:
            break
        reach = math.sqrt(truth["area_m2"] / math.pi) + 2e-3
        dist = [math.dist(s.center, truth["centre_m"]) for s in shapes]
        j = int(np.argmin(dist))
        if dist[j] <= reach and run.depths[j] is not None:
            d = run.depths[j]
            errors.append(d.mean - truth["region"].depth)
            if d.sd > 0:
                z.append(errors[-1] / d.sd)
    first = run.depths[0] if run.depths else None
    return {
        "depth_m": first.mean if first else None,
        "depth_sd_m": first.sd if first else None,
        "depth_error_m": float(np.mean(errors)) if errors else None,
        "depth_z": float(np.mean(z)) if z else None,
    }


def score_presses(
    presses, phantom: Phantom, seed: int, setup: PressSetup | None = None, fit: bool = True
) -> dict:
    """The scores of the map of ``presses`` (of run ``seed`` on ``phantom``); the same as
    the run's own when ``presses`` are its ``press_log``: the map's generator is its own.
    ``fit`` False: the map's half-maximum outlines instead of the fitted ones. The depth
    scores are not recomputed (the log keeps no force curves)."""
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
    """Every strategy on every phantom with seeds ``0..seeds-1``, one after the other in
    this process: rows in the sweep table's layout (:func:`bench_row`), in the order of
    :func:`runs` (:mod:`tissuesim.sweep.palpation` runs them on a sweep engine instead).
    ``progress`` takes each row as it ends."""
    import socket

    rows = []
    for index, name, ph, seed in runs(strategies, phantoms, seeds):
        check_stop()
        t0 = time.perf_counter()
        status, error, out = "ok", None, {}
        try:
            out = run_one(name, ph, seed, setup, budget)
        except TissueSimError as exc:  # a failed run is a row, as in a sweep
            status, error = "failed", str(exc)
        wall = time.perf_counter() - t0
        rows.append(
            bench_row(index, name, ph, seed, status, error, out, wall, socket.gethostname())
        )
        if progress is not None:
            progress(rows[-1])
    return rows


def runs(strategies: list[str], phantoms: list[Phantom], seeds: int) -> list[tuple]:
    """The benchmark's runs in table order: ``(index, strategy, phantom, seed)``."""
    todo = ((n, p, k) for n in strategies for p in phantoms for k in range(seeds))
    return [(i, n, p, k) for i, (n, p, k) in enumerate(todo)]


def bench_row(
    index: int, strategy: str, phantom: Phantom, seed: int, status, error, outputs, wall, host
) -> dict:
    """One run's row in the sweep table's layout (``task_id, index, status, error, seed,
    in.*, out.*, wall_time_s, host``)."""
    return {
        "task_id": f"{strategy}/{phantom.name}/{seed}",
        "index": index,
        "status": status,
        "error": error,
        "seed": seed,
        "in.strategy": strategy,
        "in.phantom": phantom.name,
        "in.set": phantom.set,
        **{f"out.{k}": v for k, v in outputs.items()},
        "wall_time_s": wall,
        "host": host,
    }
