"""Lateral coupling of the surface: a membrane of tension T between grid neighbours.

The thesis ignores lateral forces and names them as future work (section
4.3.3). Here each node is linked to its four neighbours; the membrane's
vertical force on node ``i`` is ``T sum_j (z_j - z_i)`` (small slopes). The
patch edges are free (a cut specimen) or fixed at the undisturbed surface
(a patch of a larger organ).

Quasi-static equilibrium (:class:`Membrane`): with ``x`` the node depths,
``F_i(x_i)`` the element forces this step and ``L`` the grid Laplacian
(positive semi-definite; fixed edges add the outside neighbours held at 0),
the indenter of surface ``s`` pushes node ``i`` down with ``lambda_i``:

.. math::

    F_i(x_i) + T (L x)_i = \\lambda_i, \\quad x_i \\ge s_i, \\quad
    \\lambda_i \\ge 0, \\quad \\lambda_i (x_i - s_i) = 0.

This is the minimum of a strictly convex energy under bounds, solved by an
active set: nodes pressed by the indenter sit on its surface, the others are
in equilibrium, solved by Newton with a lagged factorization (a sparse LU of
``diag(k) + T L`` on the free nodes, kept while the free set is unchanged and
the iteration converges fast, refactored otherwise); a node pulled by the
indenter is released, a node below the indenter's surface is pressed, until
no node changes. Warm-started from the previous step, it typically takes one
or two solves per step.
"""

import numpy as np

from tissuesim.errors import SimulationError

ACTIVE_SET_ITERATIONS = 50
NEWTON_ITERATIONS = 30
RESIDUAL_TOLERANCE = 1e-11
"""Equilibrium residual allowed on free nodes, relative to the largest node force, element's
or membrane's."""


def laplacian(z: np.ndarray, fixed_edges: bool) -> np.ndarray:
    """Sum over the grid neighbours of (z_j - z_i), ``z`` shaped ``(ny, nx)``.

    ``fixed_edges``: the surface beyond the patch is undisturbed (z = 0);
    otherwise the edges are free (no neighbour beyond).
    """
    out = np.zeros_like(z)
    for a, b in (
        ((slice(1, None), slice(None)), (slice(None, -1), slice(None))),
        ((slice(None), slice(1, None)), (slice(None), slice(None, -1))),
    ):
        diff = z[b] - z[a]
        out[a] += diff
        out[b] -= diff
    if fixed_edges:
        out[0, :] -= z[0, :]
        out[-1, :] -= z[-1, :]
        out[:, 0] -= z[:, 0]
        out[:, -1] -= z[:, -1]
    return out


def laplacian_matrix(nx: int, ny: int, fixed_edges: bool):
    """The positive semi-definite grid Laplacian ``L`` with ``(L x)_i = sum_j (x_i - x_j)``
    (nodes x fastest), the same operator as ``-laplacian``."""
    import scipy.sparse as sp  # here, not at import: the uncoupled default needs none (0.1 s)

    idx = np.arange(nx * ny).reshape(ny, nx)
    pairs = [(idx[:, :-1].ravel(), idx[:, 1:].ravel()), (idx[:-1, :].ravel(), idx[1:, :].ravel())]
    a = np.concatenate([p[0] for p in pairs])
    b = np.concatenate([p[1] for p in pairs])
    n = nx * ny
    off = sp.coo_matrix((-np.ones(2 * a.size), (np.r_[a, b], np.r_[b, a])), shape=(n, n))
    degree = -np.asarray(off.sum(axis=1)).ravel()
    if fixed_edges:
        outside = np.zeros((ny, nx))
        outside[0, :] += 1
        outside[-1, :] += 1
        outside[:, 0] += 1
        outside[:, -1] += 1
        degree += outside.ravel()
    return (off + sp.diags(degree)).tocsr()


class Membrane:
    """The coupled surface's equilibrium each step (see the module docstring).

    Args:
        nx, ny: grid nodes; tension: ``T`` [N/m]; fixed_edges: as :func:`laplacian`.
    """

    def __init__(self, nx: int, ny: int, tension: float, fixed_edges: bool):
        self.T = tension
        self.TL = (tension * laplacian_matrix(nx, ny, fixed_edges)).tocsr()
        self.active = np.zeros(nx * ny, dtype=bool)
        self._lu = None
        self._lu_free: np.ndarray | None = None
        self.solves = 0  # linear solves so far (for benchmarks)
        self.factorizations = 0

    def solve(self, s: np.ndarray, x: np.ndarray, trial) -> tuple[np.ndarray, np.ndarray]:
        """Equilibrium depths [m] and indenter forces lambda [N] under the surface ``s``
        [m] (``-inf``: no indenter above), from the start ``x`` [m]; ``trial(x)`` gives
        the element forces and tangents at depths ``x`` after this step.

        Raises:
            SimulationError: no equilibrium within the iteration limits.
        """
        x = np.array(x, dtype=float)
        active = self.active & np.isfinite(s)
        for _ in range(ACTIVE_SET_ITERATIONS):
            x[active] = s[active]
            residual = self._equilibrate(x, active, trial)
            lam = np.where(active, residual, 0.0)
            release = active & (lam < 0.0)
            press = ~active & (x < s)
            if not (release.any() or press.any()):
                self.active = active
                return x, lam
            active = (active & ~release) | press
        raise SimulationError("the membrane's contact set did not settle")

    def _equilibrate(self, x: np.ndarray, active: np.ndarray, trial) -> np.ndarray:
        """Newton on the free nodes (``x`` updated in place); returns the residual
        ``F + T L x`` at the solution (the indenter forces on the active nodes)."""
        import scipy.sparse as sp
        import scipy.sparse.linalg as spl

        free = ~active
        for it in range(NEWTON_ITERATIONS):
            force, tangent = trial(x)
            tension = self.TL @ x
            residual = force + tension
            # relative to both forces: under a stiff indenter on soft tissue the membrane
            # carries most of the load and the element forces alone set no scale
            scale = max(float(np.max(np.abs(force))), float(np.max(np.abs(tension))), 1e-300)
            if not free.any() or np.max(np.abs(residual[free])) <= RESIDUAL_TOLERANCE * scale:
                return residual
            stale = self._lu is None or not np.array_equal(free, self._lu_free) or it >= 3
            if stale:
                matrix = (self.TL + sp.diags(np.maximum(tangent, 0.0)))[free][:, free]
                self._lu = spl.splu(matrix.tocsc(), permc_spec="MMD_AT_PLUS_A")
                self._lu_free = free.copy()
                self.factorizations += 1
            x[free] -= self._lu.solve(residual[free])
            self.solves += 1
        raise SimulationError("the membrane's equilibrium did not converge")
