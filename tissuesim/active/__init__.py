"""Active palpation: strategies that choose where to press next, and a benchmark of them.

- :mod:`tissuesim.active.phantoms`: the shipped phantom set with its ground truth;
- :mod:`tissuesim.active.press`: one fast press at a point and its measured stiffness;
- :mod:`tissuesim.active.strategies`: ``next_press(presses) -> (x, y) or None``;
- :mod:`tissuesim.active.estimate`: the stiffness map (a Gaussian process) and the
  inclusions it shows;
- :mod:`tissuesim.active.score`: an estimate against the truth;
- :mod:`tissuesim.active.bench`: every strategy on every phantom, one row per run.

docs/palpation-benchmark.md.
"""

from tissuesim.active.bench import run_bench, run_one
from tissuesim.active.estimate import MapEstimate, estimate
from tissuesim.active.phantoms import Phantom, phantoms
from tissuesim.active.press import Press, Presser, PressSetup
from tissuesim.active.strategies import STRATEGIES, Strategy, make_strategy

__all__ = [
    "STRATEGIES",
    "MapEstimate",
    "Phantom",
    "Press",
    "PressSetup",
    "Presser",
    "Strategy",
    "estimate",
    "make_strategy",
    "phantoms",
    "run_bench",
    "run_one",
]
