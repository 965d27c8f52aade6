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

The hot loop (:meth:`Elements.step`) works in preallocated buffers only.
"""

import numpy as np

from tissuesim.errors import ModelValidityError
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
    """

    def __init__(self, network: Network):
        self.network = net = network
        n, nb = net.n, net.nb
        self.x0 = np.zeros(n)
        self.d = np.zeros((nb, n))
        self.force = np.zeros(n)
        self.branch_forces = np.zeros((nb, n))
        self.rate = np.zeros(n)  # depth rate of the last step [m/s]
        self._nonlinear_branches = bool(np.any(net.kappa))
        self._nonlinear_k0 = bool(np.any(net.kappa0))
        self._gated = bool(np.any(net.delta))
        self._damped = bool(np.any(net.b0))
        # Parameters equal across elements (the usual homogeneous tissue grid)
        # are kept as broadcast columns: it halves the memory traffic of the step.
        self._k0 = _compact(net.k0)
        self._kappa0 = _compact(net.kappa0)
        self._b0 = _compact(net.b0)
        self._k = _compact(net.k)
        self._kappa = _compact(net.kappa)
        self._delta = _compact(net.delta)
        self._k_over_b = _compact(net.k / net.b)
        # buffers of the hot loop
        self._exp_kd = np.ones((nb, n))  # exp(kappa d), reused by the next step
        self._lam_h = np.empty((nb, n))
        self._phi = np.ones((nb, n))
        self._work = np.empty((nb, n))
        self._dr = np.empty(n)
        self._r = np.zeros(n)
        self._tmp = np.empty(n)
        self._engaged_buf = np.zeros(n, dtype=bool)
        self._neg_kbh = np.empty_like(self._k_over_b)
        self._kbh_h: float | None = None  # dt for which _neg_kbh is valid
        self._phi_h: float | None = None  # dt for which the linear _phi is valid
        self._h = 0.0

    def reset(self) -> None:
        """Back to rest, undeformed."""
        for a in (self.x0, self.d, self.force, self.branch_forces, self.rate, self._r):
            a.fill(0.0)
        self._exp_kd.fill(1.0)

    # ------------------------------------------------------------------ step
    def step(self, x0_new: np.ndarray | float, dt: float) -> np.ndarray:
        """Advance every element by ``dt`` [s] to depths ``x0_new`` [m].

        Returns:
            The reaction forces [N] (the :attr:`force` buffer itself).

        Raises:
            ModelValidityError: a force became non-finite (exponentials overflow:
                the deformation is outside the model's validity).
        """
        net = self.network
        h = float(dt)
        self._h = h
        dr, tmp = self._dr, self._tmp
        # branch input increment dr = r_new - r_old, r = max(x0 - delta, 0)
        if self._gated:
            np.subtract(x0_new, self._delta, out=tmp)
            np.maximum(tmp, 0.0, out=tmp)
            np.subtract(tmp, self._r, out=dr)
            self._r[:] = tmp
        else:
            np.subtract(x0_new, self.x0, out=dr)
        if self._damped:
            if h > 0.0:
                np.subtract(x0_new, self.x0, out=self.rate)
                self.rate /= h
            else:
                self.rate.fill(0.0)  # the impulse of a jump is not representable
        self.x0[:] = x0_new

        d, z, phi, work = self.d, self._lam_h, self._phi, self._work
        if net.nb:
            if self._kbh_h != h:  # -(k h / b), refreshed when dt changes
                np.multiply(self._k_over_b, -h, out=self._neg_kbh)
                self._kbh_h = h
                self._phi_h = None
            if h == 0.0:  # a jump: springs follow, dampers stay
                phi.fill(1.0)
                work.fill(0.0)
                self._phi_h = None
            elif self._nonlinear_branches:
                # z = -lam h with lam = g'(d_n) = (k/b) e^{kappa d} (1 + kappa d);
                # work = -h g(d_n) = -(k h/b) d e^{kappa d}.  z = 0 only if
                # 1 + kappa d = 0 exactly, a set of measure zero.
                np.multiply(self._neg_kbh, self._exp_kd, out=phi)
                np.multiply(phi, d, out=work)
                np.multiply(self._kappa, work, out=z)
                z += phi
                np.expm1(z, out=phi)
                phi /= z
            else:
                if self._phi_h != h:
                    z[:] = self._neg_kbh
                    np.expm1(z, out=phi)
                    phi /= z
                    self._phi_h = h
                np.multiply(self._neg_kbh, d, out=work)
            # d += phi1 (dr - h g)
            work += dr
            work *= phi
            d += work
            # branch forces k d e^{kappa d}
            if self._nonlinear_branches:
                np.multiply(self._kappa, d, out=self._exp_kd)
                np.exp(self._exp_kd, out=self._exp_kd)
                np.multiply(d, self._exp_kd, out=self.branch_forces)
                self.branch_forces *= self._k
            else:
                np.multiply(d, self._k, out=self.branch_forces)
            self.force[:] = self.branch_forces[0]
            for row in self.branch_forces[1:]:
                self.force += row
            if self._gated:  # a branch pushes on the surface only once engaged
                np.greater(self.x0, self._delta, out=self._engaged_buf)
                self.force *= self._engaged_buf
        else:
            self.force.fill(0.0)

        # equilibrium spring k0 x0 e^{kappa0 x0}
        if self._nonlinear_k0:
            np.multiply(self._kappa0, self.x0, out=tmp)
            np.exp(tmp, out=tmp)
            tmp *= self.x0
        else:
            tmp[:] = self.x0
        tmp *= self._k0
        self.force += tmp
        if self._damped:
            np.multiply(self._b0, self.rate, out=tmp)
            self.force += tmp

        if not np.isfinite(self.force.sum()):
            raise ModelValidityError(
                "force is not finite: the deformation is outside the model's validity "
                f"(exponentials overflow; largest depth {np.nanmax(np.abs(self.x0)):.4g} m)"
            )
        return self.force

    # ------------------------------------------------------------ tangents
    def _engaged(self) -> np.ndarray:
        return (self.x0 > self.network.delta).astype(float) if self._gated else 1.0

    def _branch_slopes(self) -> np.ndarray:
        """d f_j / d d_j = k e^{kappa d} (1 + kappa d) at the current state [N/m]."""
        net = self.network
        return net.k * np.exp(net.kappa * self.d) * (1.0 + net.kappa * self.d)

    def _k0_slope(self) -> np.ndarray:
        net = self.network
        a = net.kappa0 * self.x0
        return net.k0 * np.exp(a) * (1.0 + a)

    def instantaneous_stiffness(self) -> np.ndarray:
        """dF/dx0 with the dampers frozen [N/m], ``(n,)``.

        This is the elastic tangent ``c0`` of the force-control form (Eq. 5.9).
        """
        return self._k0_slope() + self._engaged() * self._branch_slopes().sum(axis=0)

    def tangent_stiffness(self) -> np.ndarray:
        """dF_{n+1}/dx0_{n+1} of the last step, the consistent tangent [N/m].

        Includes how the branch states of the step respond to the new depth
        (``phi1`` factor) and the parallel damper ``b0 / dt``; this is the
        stiffness an implicit coupling (e.g. MuJoCo) needs. Valid for dt > 0.
        """
        branches = self._engaged() * (self._branch_slopes() * self._phi).sum(axis=0)
        damper = self.network.b0 / self._h if self._h > 0 else 0.0
        return self._k0_slope() + branches + damper

    # -------------------------------------------------------------- energy
    def stored_energy(self) -> np.ndarray:
        """Elastic energy in every spring [J], ``(n,)``."""
        net = self.network
        return _spring_energy(net.k0, net.kappa0, self.x0) + _spring_energy(
            net.k, net.kappa, self.d
        ).sum(axis=0)

    def dissipation_power(self) -> np.ndarray:
        """Power dissipated in the dampers [W], ``(n,)``: sum f_j^2 / b_j + b0 v^2."""
        net = self.network
        return (self.branch_forces**2 / net.b).sum(axis=0) + net.b0 * self.rate**2


def _compact(a: np.ndarray) -> np.ndarray:
    """``a`` as one broadcast column when all elements share its values."""
    if a.shape[-1] > 1 and np.all(a == a[..., :1]):
        return np.ascontiguousarray(a[..., :1])
    return a


def _spring_energy(k: np.ndarray, kappa: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Integral of k s e^{kappa s} ds from 0 to x [J]."""
    a = kappa * x
    small = np.abs(a) < 1e-4
    safe_kappa = np.where(small, 1.0, kappa)
    exact = k * (np.exp(a) * (a - 1.0) + 1.0) / safe_kappa**2
    series = k * x**2 * (0.5 + a / 3.0 + a**2 / 8.0)
    return np.where(small, series, exact)
