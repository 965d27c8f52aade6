"""Closed-form responses of the linear models (superposition of ramps).

For a piecewise-linear depth with jumps ``J_k`` and slope changes ``dv_k`` at
knots ``t_k`` (starting from rest), linearity gives exactly

.. math::

    F(t) = \\sum_k H(t - t_k) \\left[J_k G(t - t_k) + \\Delta v_k R(t - t_k)\\right]
           + b_0 \\dot u(t),

with the relaxation function ``G`` and its integral ``R`` (:class:`Prony`).
An ideal step is the special case of one jump (Eq. 4.8), a ramp from rest the
case of one slope change (Eq. 4.11).
"""

import numpy as np

from tissuesim.protocols import History
from tissuesim.rheology.base import LinearModel


def step_response(model: LinearModel, t: np.ndarray, depth: float) -> np.ndarray:
    """Force [N] at times ``t`` [s] > 0 after an ideal step to ``depth`` [m] (Eq. 4.8)."""
    return depth * model.prony().relaxation(t)


def ramp_response(model: LinearModel, t: np.ndarray, rate: float) -> np.ndarray:
    """Force [N] at ``t`` [s] > 0 of a constant ``rate`` [m/s] from rest (Eq. 4.11)."""
    p = model.prony()
    return rate * (p.ramp_integral(t) + p.b0)


def response(model: LinearModel, history: History) -> np.ndarray:
    """Force [N] at the history's sample times, by superposition over its knots."""
    p = model.prony()
    kt, kx = history.knots_t, history.knots_x
    t = history.t
    slopes = np.diff(kx) / np.diff(kt) if kt.size > 1 else np.zeros(0)
    # slope entering and leaving each knot (0 before the first, 0 after the last)
    before = np.concatenate([[0.0], slopes])
    after = np.concatenate([slopes, [0.0]])
    jumps = np.zeros_like(kx)
    jumps[0] = kx[0]  # from rest at zero depth
    force = np.zeros_like(t)
    for tk, jk, dv in zip(kt, jumps, after - before, strict=True):
        tau = t - tk
        on = tau >= 0
        if jk:
            force[on] += jk * p.relaxation(tau[on])
        if dv:
            force[on] += dv * p.ramp_integral(tau[on])
    if p.b0:
        # rate of the segment ending at each sample (0 at the first sample)
        seg = np.clip(np.searchsorted(kt, t, side="left") - 1, 0, max(slopes.size - 1, 0))
        rate = slopes[seg] if slopes.size else np.zeros_like(t)
        rate = np.where(t > kt[0], rate, 0.0)
        rate = np.where(t > kt[-1], 0.0, rate)
        force += p.b0 * rate
    return force
