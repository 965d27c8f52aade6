"""Slow reference path: the model ODEs integrated by ``scipy.integrate.solve_ivp``.

Independent of :mod:`elements`: it integrates the virtual-point positions
``x_j`` of the thesis's equations (Eqs. 4.14-4.16) rather than the spring
extensions, with an adaptive method, and the Maxwell-Kelvin model through its
own five-element network rather than its equivalent relaxation spectrum. Used
by the tests and the benchmark; not meant to be fast.
"""

import numpy as np
from scipy.integrate import solve_ivp

from tissuesim.protocols import History
from tissuesim.rheology.base import ModelParams
from tissuesim.rheology.maxwell_kelvin import MaxwellKelvin


def reference_force(
    model: ModelParams,
    history: History,
    method: str = "Radau",
    rtol: float = 1e-10,
    atol: float = 1e-14,
) -> np.ndarray:
    """Force [N] at the history's samples, from rest, by ``solve_ivp``.

    Segments between knots are integrated separately, so the kinks of the
    piecewise-linear input never sit inside an adaptive step (every knot of a
    :class:`History` is one of its samples).
    """
    if isinstance(model, MaxwellKelvin):
        rhs, force, n_states = _maxwell_kelvin(model)
    else:
        rhs, force, n_states = _network(model)
    t, x = history.t, history.x
    kt, kx = history.knots_t, history.knots_x
    state = np.zeros(n_states)  # dampers at rest; the first depth is reached instantly
    out = np.empty_like(t)
    out[0] = force(x[0], state, 0.0)
    for a in range(kt.size - 1):
        t0, t1 = kt[a], kt[a + 1]
        v = (kx[a + 1] - kx[a]) / (t1 - t0)
        u = lambda s, x_a=kx[a], t_a=t0, v=v: x_a + v * (s - t_a)  # noqa: E731
        mask = (t > t0) & (t <= t1)
        sol = solve_ivp(
            lambda s, y, u=u, v=v: rhs(u(s), v, y),
            (t0, t1),
            state,
            method=method,
            t_eval=t[mask],
            rtol=rtol,
            atol=atol,
        )
        if not sol.success:
            raise RuntimeError(f"reference integration failed: {sol.message}")
        for j, s in enumerate(sol.t):
            out[np.flatnonzero(mask)[j]] = force(u(s), sol.y[:, j], v)
        state = sol.y[:, -1]  # every knot is a sample, so t1 was evaluated
    return out


def _network(model: ModelParams):
    net = model.network()
    k0, kappa0, b0, delta = net.k0[0], net.kappa0[0], net.b0[0], net.delta[0]
    k, kappa, b = net.k[:, 0], net.kappa[:, 0], net.b[:, 0]

    def spring(stretch):
        return k * stretch * np.exp(kappa * stretch)

    def rhs(u, v, xj):  # virtual points between spring and damper, Eq. 4.15
        r = max(u - delta, 0.0)
        return spring(r - xj) / b

    def force(u, xj, v):  # Eq. 4.16 (+ b0 for Kelvin-Voigt)
        r = max(u - delta, 0.0)
        engaged = 1.0 if u > delta else 0.0
        return k0 * u * np.exp(kappa0 * u) + b0 * v + engaged * float(np.sum(spring(r - xj)))

    return rhs, force, net.nb


def _maxwell_kelvin(m: MaxwellKelvin):
    """States: y (series damper b2 travel), z (Kelvin damper b1 travel)."""
    k0, k1, b1, k2, b2 = m.k0, m.k1, m.b1, m.k2, m.b2

    def kelvin_stretch(u, y, z):  # force balance k2 (u - s - y) = k0 s + k1 (s - z)
        return (k2 * (u - y) + k1 * z) / (k0 + k1 + k2)

    def rhs(u, v, state):
        y, z = state
        s = kelvin_stretch(u, y, z)
        f = k2 * (u - s - y)
        return np.array([f / b2, k1 * (s - z) / b1])

    def force(u, state, v):
        y, z = state
        return k2 * (u - kelvin_stretch(u, y, z) - y)

    return rhs, force, 2
