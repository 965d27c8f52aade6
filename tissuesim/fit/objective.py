"""Batched model forces, weighted residuals and their Jacobian over all curves.

Weightings (residuals of each curve also divided by the square root of its
sample count, so that every curve counts equally):

- ``peak``: ``(F - f) / peak``, the error as a fraction of the curve's peak force;
- ``relative``: ``(F - f) / max(|f|, eps)``, the relative error of every sample
  (``eps = REL_FLOOR * peak`` keeps samples near zero force, where the
  measured force is mostly noise, from dominating);
- ``log``: ``asinh(F / eps) - asinh(f / eps)``, the difference of the logarithms
  of the forces where they are well above ``eps`` and linear near zero.

The Jacobian d residuals / d theta is exact for the discrete simulation: the
kernel's forward sensitivities (:func:`tissuesim.rheology.kernel.run_sensitivities`)
give the force's derivatives with respect to the network's parameters, and the
map from theta to those parameters is differentiated by central differences
(it involves no simulation). Models that do not map onto the network (QLV)
use their own sensitivities when they have them, forward differences otherwise.
"""

import math

import numpy as np

from tissuesim.errors import ModelValidityError, ParameterError
from tissuesim.fit.curves import FitCurve
from tissuesim.fit.space import Space
from tissuesim.rheology import Network, kernel
from tissuesim.rheology.elements import kernel_params
from tissuesim.simulate import simulate_batch_or_nan

WEIGHTINGS = ("peak", "relative", "log")

REL_FLOOR = 1e-3
"""Force [fraction of the curve's peak] below which the relative and log weightings
stop growing (about the noise of a load cell read at 1e-3 of its range)."""

FAIL = 1e3
"""Residual [in units of the weighted error] given to every sample of a parameter set
whose simulation overflows or breaks a model rule."""

MAP_STEP = 1e-5
"""Central-difference step of the theta -> network-parameter map (no simulation:
truncation and rounding both near 1e-11 relative)."""


def network_vector(net: Network) -> np.ndarray:
    """The parameters of a one-element network in the order of :func:`network_gradient`:
    ``k0, kappa0, b0, delta, k_j, kappa_j, b_j`` (branches in order)."""
    return np.concatenate(
        [net.k0, net.kappa0, net.b0, net.delta, net.k[:, 0], net.kappa[:, 0], net.b[:, 0]]
    )


def network_gradient(net: Network, t: np.ndarray, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Force [N] ``(T,)`` of a one-element network under depths ``x`` [m] at times ``t``
    [s], and its derivatives ``(T, 4 + 3 nb)`` with respect to :func:`network_vector`.

    Raises:
        ModelValidityError: the force overflows.
    """
    pe, pb, pid, gated = kernel_params(net)
    nb = net.nb
    out = np.empty((t.size, 1))
    dout = np.empty((t.size, 4 + 3 * nb, 1))
    if not kernel.run_sensitivities(t, x[:, None], pe, pb, pid, gated, out, dout):
        raise ModelValidityError("force is not finite (exponentials overflow)")
    g = dout[:, :, 0]
    k, b = net.k[:, 0], net.b[:, 0]
    dc = g[:, 4 + 2 * nb :]  # dF/dc_j, c_j = k_j / b_j
    grad = np.empty_like(g)
    grad[:, :4] = g[:, :4]
    grad[:, 4 : 4 + nb] = g[:, 4 : 4 + nb] + dc / b  # dF/dk_j, b_j fixed
    grad[:, 4 + nb : 4 + 2 * nb] = g[:, 4 + nb : 4 + 2 * nb]
    grad[:, 4 + 2 * nb :] = -dc * k / b**2  # dF/db_j
    return out[:, 0], grad


class Objective:
    """Batched model forces and residuals over all curves.

    ``evaluations`` counts simulated parameter sets (one batch of P sets
    counts P; a run with sensitivities counts one).
    """

    def __init__(self, space: Space, curves: list[FitCurve], weighting: str = "peak"):
        if weighting not in WEIGHTINGS:
            raise ParameterError(
                "weighting", f"must be one of {', '.join(WEIGHTINGS)}, got {weighting!r}"
            )
        self.space = space
        self.curves = curves
        self.weighting = weighting
        self.evaluations = 0
        root_n = [math.sqrt(c.samples) for c in curves]
        self._root_n = root_n
        self._eps = [REL_FLOOR * c.peak for c in curves]
        if weighting == "peak":  # as before the weightings: a failed set costs 1e3 N a sample
            self._w = [
                np.full(c.samples, 1.0 / (c.peak * r)) for c, r in zip(curves, root_n, strict=True)
            ]
            self._fail = np.concatenate([FAIL * w for w in self._w])
        else:
            self._w = [
                1.0 / (np.maximum(np.abs(c.f), e) * r)
                for c, e, r in zip(curves, self._eps, root_n, strict=True)
            ]
            self._fail = np.concatenate(
                [np.full(c.samples, FAIL / r) for c, r in zip(curves, root_n, strict=True)]
            )
        self._cache: tuple[bytes, np.ndarray, np.ndarray] | None = None

    # ------------------------------------------------------------ forces
    def forces(self, thetas: np.ndarray) -> list[np.ndarray]:
        """Model forces [N] per curve, ``(samples, P)``; NaN for invalid or overflowing sets."""
        thetas = np.atleast_2d(thetas)
        self.evaluations += thetas.shape[0]
        params, valid = self.space.params_list(thetas)
        out = []
        for c in self.curves:
            f = np.full((c.samples, valid.size), np.nan)
            if params:
                f[:, valid] = batch_forces(self.space.model, params, c.t_sim, c.x_sim)[c.at]
            out.append(f)
        return out

    def weigh(self, j: int, f: np.ndarray) -> np.ndarray:
        """Weighted residuals of curve ``j`` for model forces ``f`` [N] ``(samples, ...)``."""
        c = self.curves[j]
        if self.weighting == "log":
            e = self._eps[j]
            return (np.arcsinh(f / e) - np.arcsinh(c.f / e).reshape(-1, *[1] * (f.ndim - 1))) / (
                self._root_n[j]
            )
        return (f - c.f.reshape(-1, *[1] * (f.ndim - 1))) * self._w[j].reshape(
            -1, *[1] * (f.ndim - 1)
        )

    def residuals(self, thetas: np.ndarray) -> np.ndarray:
        """Weighted residuals, ``(P, N)``; overflowing or invalid sets get :data:`FAIL`."""
        parts = [self.weigh(j, f) for j, f in enumerate(self.forces(thetas))]
        r = np.concatenate(parts, axis=0).T
        bad = ~np.all(np.isfinite(r), axis=1)
        r[bad] = self._fail
        return r

    def rmse_sum(self, thetas: np.ndarray) -> np.ndarray:
        """The thesis's cost, sum of per-curve RMSE [N], ``(P,)`` (inf on overflow)."""
        total = 0.0
        for f, c in zip(self.forces(thetas), self.curves, strict=True):
            total = total + np.sqrt(np.mean((f - c.f[:, None]) ** 2, axis=0))
        return np.where(np.isfinite(total), total, np.inf)

    # ---------------------------------------------------------- jacobian
    @property
    def exact(self) -> bool:
        """True when the model has an exact Jacobian (the network's sensitivities)."""
        return self.space.model.uses_network

    def jacobian(self, theta: np.ndarray, rel_step: float = 1e-6) -> np.ndarray:
        """d residuals / d theta by forward differences, all columns in one batch."""
        p = theta.size
        steps = np.full(p, rel_step)
        # step away from the upper bound so every column stays inside
        steps = np.where(theta + steps > self.space.upper, -steps, steps)
        batch = np.vstack([theta, theta + np.diag(steps)])
        r = self.residuals(batch)
        return ((r[1:] - r[0]) / steps[:, None]).T

    def residuals_and_jacobian(self, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Weighted residuals ``(N,)`` and their exact Jacobian ``(N, p)`` at ``theta``
        (one simulation with sensitivities; the last result is kept, so that a
        least-squares solver asking for both at one point pays once)."""
        key = np.asarray(theta, dtype=float).tobytes()
        if self._cache is not None and self._cache[0] == key:
            return self._cache[1], self._cache[2]
        if not self.exact:
            r = self.residuals(theta)[0]
            jac = self.jacobian(theta)
        else:
            r, jac = self._exact(np.asarray(theta, dtype=float))
        self._cache = (key, r, jac)
        return r, jac

    def _exact(self, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        self.evaluations += 1
        try:
            net = self.space.params(theta).network()
            dq = self._map_jacobian(theta, net)
            rs, js = [], []
            for j, c in enumerate(self.curves):
                f, grad = network_gradient(net, c.t_sim, c.x_sim)
                f, grad = f[c.at], grad[c.at] @ dq
                if self.weighting == "log":
                    scale = 1.0 / (np.sqrt(self._eps[j] ** 2 + f**2) * self._root_n[j])
                else:
                    scale = self._w[j]
                rs.append(self.weigh(j, f))
                js.append(grad * scale[:, None])
            r, jac = np.concatenate(rs), np.vstack(js)
        except (ParameterError, ModelValidityError):
            return self._fail.copy(), np.zeros((self._fail.size, theta.size))
        if not (np.all(np.isfinite(r)) and np.all(np.isfinite(jac))):
            return self._fail.copy(), np.zeros_like(jac)
        return r, jac

    def _map_jacobian(self, theta: np.ndarray, net: Network) -> np.ndarray:
        """d network_vector / d theta ``(4 + 3 nb, p)``, by central differences of the map."""
        cols = []
        for i in range(theta.size):
            step = np.zeros_like(theta)
            step[i] = MAP_STEP
            up = network_vector(self.space.params(theta + step).network())
            down = network_vector(self.space.params(theta - step).network())
            cols.append((up - down) / (2 * MAP_STEP))
        return np.column_stack(cols)


def batch_forces(model: type, params: list, t: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Forces [N] ``(T, P)`` of parameter sets ``params`` of ``model`` under one depth
    history ``x`` [m] at times ``t`` [s]; NaN for a set whose force overflows."""
    if not model.uses_network:
        return model.simulate_batch(params, t, x)
    net = Network.concat([p.network() for p in params])
    return simulate_batch_or_nan(net, t, np.repeat(x[:, None], net.n, axis=1))
