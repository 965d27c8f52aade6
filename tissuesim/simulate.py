"""Reaction force of elements under indentation histories (the fast path)."""

from dataclasses import dataclass

import numpy as np

from tissuesim.protocols import History
from tissuesim.rheology.base import ModelParams
from tissuesim.rheology.elements import Elements
from tissuesim.rheology.network import Network


@dataclass(frozen=True, eq=False)
class Response:
    """Times [s], depths [m] and reaction forces [N] of one simulation."""

    t: np.ndarray
    x: np.ndarray
    force: np.ndarray

    @property
    def peak_force(self) -> float:
        """Largest absolute force [N] (signed value)."""
        return float(self.force[np.argmax(np.abs(self.force))])

    @property
    def final_force(self) -> float:
        """[N]"""
        return float(self.force[-1])


def simulate(model: ModelParams | Network, history: History) -> Response:
    """Force [N] of one element under ``history``, from rest.

    The first sample's depth is reached instantaneously; then each step moves
    the depth linearly to the next sample.

    Raises:
        ModelValidityError: the deformation is outside the model's validity.
    """
    net = model.network() if isinstance(model, ModelParams) else model
    forces = simulate_batch(net, history.t, history.x[:, None])
    return Response(t=history.t, x=history.x, force=forces[:, 0])


def simulate_batch(network: Network, t: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Forces [N], ``(T, n)``, of ``n`` elements driven by depths ``x`` [m], ``(T, n)``.

    All elements share the sample times ``t`` [s] (``(T,)``); each has its own
    parameters (``network`` has ``n`` elements) and its own depth history.
    """
    x = np.asarray(x, dtype=float)
    if x.ndim == 1:
        x = x[:, None]
    if x.shape[1] != network.n and network.n == 1:
        network = network.tile(x.shape[1])
    elements = Elements(network)
    out = np.empty((t.size, network.n))
    dts = np.diff(t, prepend=t[0])
    # overflow is detected by the engine and raised as ModelValidityError;
    # numpy's own RuntimeWarning would only add noise to that one message
    with np.errstate(over="ignore", invalid="ignore"):
        for i in range(t.size):
            out[i] = elements.step(x[i], dts[i])
    return out
