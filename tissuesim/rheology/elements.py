"""Vectorised state and time stepping of many viscoelastic elements at once.

Integration scheme (one scheme for every model). Between two samples the depth
is linear in time, so each branch obeys the scalar ODE
``d' = v - g(d)``, ``g(d) = (k/b) d exp(kappa d)``, with ``v`` constant. We take
one exponential Rosenbrock-Euler step: ``g`` is linearised at the start of the
step (slope ``lam = g'(d_n)``) and the linear ODE is solved exactly,

.. math::

    d_{n+1} = d_n + h\\,\\varphi_1(-\\lambda h)\\,(v - g(d_n)),
    \\qquad \\varphi_1(z) = \\frac{e^z - 1}{z}.

Properties (all tested):

- exact for linear branches (kappa = 0): the exact first-order-hold solution;
- second order for nonlinear branches (Hochbruck, Ostermann & Schweitzer,
  SIAM J. Numer. Anal. 47, 2009); ``tests/test_elements.py`` measures it;
- unconditionally stable for ``lam >= 0``: as ``lam h -> inf`` the step becomes
  a Newton step onto the branch's equilibrium, so very stiff branches (e.g.
  Table 6.3 sample 12, b2 = 0.07 N s/m) relax without oscillation at 1 ms.
  For ``d < -1/kappa`` the thesis's spring law ``k d exp(kappa d)`` has a
  negative slope (unphysical tension softening); the model is meant for
  compression and the scheme then follows that unstable branch faithfully.

The step itself is compiled (:mod:`tissuesim.rheology.kernel`); this class
holds the state and the tangents derived from it.
"""

import numpy as np

from tissuesim.errors import ModelValidityError
from tissuesim.rheology import kernel
from tissuesim.rheology.kernel import spring_energy, spring_slope
from tissuesim.rheology.network import Network


class Elements:
    """``n`` elements of one network, stepped together.

    The elements start at rest, undeformed (``x0 = 0``, all branch springs
    relaxed). :meth:`step` moves every element's depth linearly in time to its
    new value over ``dt``; ``dt = 0`` is an instantaneous jump (an ideal step:
    springs follow, dampers do not move).

    Attributes (read-only views, updated in place by :meth:`step`):
        x0: depths [m], ``(n,)``.
        d: branch spring extensions [m], ``(nb, n)``.
        force: reaction forces [N], ``(n,)``.
        branch_forces: force through each Maxwell branch [N], ``(nb, n)``.
        rate: depth rate of the last step [m/s], ``(n,)``.
    """

    def __init__(self, network: Network):
        self.network = net = network
        self.pe, self.pb, self.pid, self.gated = kernel_params(net)
        self.se, self.sb = kernel.new_state(net.n, net.nb)
        self.x0, self.rate, self.force = self.se[0], self.se[2], self.se[3]
        self.d, self.branch_forces = self.sb[0], self.sb[2]

    def reset(self) -> None:
        """Back to rest, undeformed."""
        self.se[:], self.sb[:] = kernel.new_state(self.network.n, self.network.nb)

    # ------------------------------------------------------------------ step
    def step(self, x0_new: np.ndarray | float, dt: float) -> np.ndarray:
        """Advance every element by ``dt`` [s] to depths ``x0_new`` [m].

        Returns:
            The reaction forces [N] (the :attr:`force` buffer itself).

        Raises:
            ModelValidityError: a force became non-finite (exponentials overflow:
                the deformation is outside the model's validity).
        """
        x_new = np.asarray(x0_new, dtype=float)
        if x_new.shape != self.x0.shape:
            x_new = np.broadcast_to(x_new, self.x0.shape).copy()
        if not kernel.advance(
            x_new, float(dt), self.pe, self.pb, self.pid, self.gated, self.se, self.sb
        ):
            raise ModelValidityError(overflow_message(self.x0))
        return self.force

    # ------------------------------------------------------------ tangents
    def _engaged(self) -> np.ndarray:
        return (self.x0 > self.network.delta).astype(float) if self.gated else 1.0

    def instantaneous_stiffness(self) -> np.ndarray:
        """dF/dx0 with the dampers frozen [N/m], ``(n,)``.

        This is the elastic tangent ``c0`` of the force-control form (Eq. 5.9).
        """
        net = self.network
        branches = spring_slope(net.k, net.kappa, self.d).sum(axis=0)
        return spring_slope(net.k0, net.kappa0, self.x0) + self._engaged() * branches

    def tangent_stiffness(self) -> np.ndarray:
        """dF_{n+1}/dx0_{n+1} of the last step, the consistent tangent [N/m].

        Includes how the branch states of the step respond to the new depth
        (``phi1`` factor) and the parallel damper ``b0 / dt``; this is the
        stiffness an implicit coupling (e.g. MuJoCo) needs.
        """
        return self.se[4]

    # -------------------------------------------------------------- energy
    def stored_energy(self) -> np.ndarray:
        """Elastic energy in every spring [J], ``(n,)``."""
        net = self.network
        return spring_energy(net.k0, net.kappa0, self.x0) + spring_energy(
            net.k, net.kappa, self.d
        ).sum(axis=0)

    def dissipation_power(self) -> np.ndarray:
        """Power dissipated in the dampers [W], ``(n,)``: sum f_j^2 / b_j + b0 v^2."""
        net = self.network
        return (self.branch_forces**2 / net.b).sum(axis=0) + net.b0 * self.rate**2


def kernel_params(net: Network) -> tuple[np.ndarray, np.ndarray, np.ndarray, bool]:
    """The network as the kernel's arrays: parameter sets ``pe`` ``(4, m)`` and ``pb``
    ``(3, nb, m)`` (rows: :data:`kernel.PE_ROWS`, :data:`kernel.PB_ROWS`), the set ``pid``
    ``(n,)`` of every element, and the gating flag.

    A uniform tissue is one set (``m = 1``: the kernel's fast pass keeps it in
    registers); any other network one set per element, in order (``pid`` the identity:
    contiguous loads, which vectorise, where a table of distinct sets would need
    gathers)."""
    n, nb = net.n, net.nb
    columns = np.empty((4 + 3 * nb, n))
    columns[0], columns[1], columns[2], columns[3] = net.k0, net.kappa0, net.b0, net.delta
    columns[4 : 4 + nb] = net.k
    columns[4 + nb : 4 + 2 * nb] = net.kappa
    columns[4 + 2 * nb :] = net.k / net.b
    if np.all(columns == columns[:, :1]):
        columns, pid = columns[:, :1], np.zeros(n, dtype=np.int64)
    else:
        pid = np.arange(n, dtype=np.int64)
    pe = np.ascontiguousarray(columns[:4])
    pb = np.ascontiguousarray(columns[4:].reshape(3, nb, columns.shape[1]))
    return pe, pb, pid, bool(np.any(net.delta))


def overflow_message(x0: np.ndarray) -> str:
    return (
        "force is not finite: the deformation is outside the model's validity "
        f"(exponentials overflow; largest depth {np.nanmax(np.abs(x0)):.4g} m)"
    )
