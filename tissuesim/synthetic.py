"""Synthetic measured curves: a model's force, sampled like a sensor, with noise.

Used to test identification end to end (fit a known truth back) and by the
fitting benchmark.
"""

import numpy as np

from tissuesim.curves import Curve
from tissuesim.protocols import History
from tissuesim.rheology import ModelParams
from tissuesim.simulate import simulate


def sampled_curve(
    model: ModelParams,
    history: History,
    rate_hz: float,
    noise_n: float = 0.0,
    rng: np.random.Generator | None = None,
    name: str = "synthetic",
) -> Curve:
    """The force of ``model`` under ``history`` (finely stepped), read at ``rate_hz`` [Hz].

    ``noise_n`` [N] is the standard deviation of Gaussian noise added to the force.
    """
    truth = simulate(model, history)
    t = np.arange(0.0, history.t[-1] + 1e-12, 1.0 / rate_hz)
    f = np.interp(t, truth.t, truth.force)
    if noise_n > 0:
        f = f + (rng or np.random.default_rng()).normal(0.0, noise_n, t.size)
    return Curve(t=t, x=np.interp(t, history.t, history.x), f=f, source=name)
